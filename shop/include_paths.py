"""The one read-time evaluation a domain file may hold: the path of an ``:include``.

SHOP2 domain files split into several files name the part to include by a
path computed when the file is read, relative to the file itself::

    (:include axioms #.(merge-pathnames "axioms.lisp" (or *compile-file-truename* *load-truename*)))

Our reader evaluates nothing, so it reads ``#.`` as a marker before the form.
This module turns exactly that idiom into a path, and refuses anything else
after ``#.`` with the form's file, line and column: ``merge-pathnames`` of a
string and a default, the default being ``*load-truename*``,
``*compile-file-truename*`` (both: the including file) or an ``or`` of them,
or a string. The path is resolved against the including file, as under
SBCL, and must stay inside that file's directory (links followed): a domain
file names its parts, never a file elsewhere on the machine.
"""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath
from typing import Any

from .errors import ShopDomainError
from .reader import SourceText
from .terms import LispString, format_term

__all__ = ["computed_include"]

_TRUENAMES = ("*LOAD-TRUENAME*", "*COMPILE-FILE-TRUENAME*")
_IDIOMS = ("(merge-pathnames \"file.lisp\" (or *compile-file-truename* *load-truename*)), "
           "either truename alone, or a string")


def computed_include(item: tuple[Any, ...], src: SourceText) -> tuple[Any, ...]:
    """``(:include NAME #. FORM)`` as ``(:include NAME "PATH")``; any other item unchanged.

    Raises :class:`ShopDomainError` for a form that is not one of the
    pathname idioms, and for a path outside the including file's directory.
    """
    if len(item) != 4 or item[2] != "#.":
        return item
    if src.filename == "<string>":
        raise src.error(f":include {format_term(item[1])}: a path computed with #. needs the including file's "
                        "name (*load-truename*), and this text was not read from a file", item, cls=ShopDomainError)
    including = Path(os.path.abspath(src.filename))
    path = Path(os.path.normpath(_pathname(item[3], including, src, item)))
    home = including.parent.resolve()
    resolved = path.resolve()
    if resolved != home and home not in resolved.parents:
        raise src.error(f":include {format_term(item[1])}: expected a file in {home} (the including file's "
                        f"directory), found {path}, outside it", item[3], cls=ShopDomainError)
    return item[:2] + (LispString(str(path)),)


def _pathname(form: Any, including: Path, src: SourceText, item: Any) -> str:
    """The pathname FORM evaluates to under SBCL while INCLUDING is read."""
    if isinstance(form, LispString):
        return str(form)
    if form in _TRUENAMES:
        return str(including)
    if type(form) is tuple and form and form[0] == "OR" and len(form) > 1:
        return _pathname(form[1], including, src, item)  # a truename is never NIL while a file is read
    if type(form) is tuple and len(form) == 3 and form[0] == "MERGE-PATHNAMES" and isinstance(form[1], LispString):
        return _merge(str(form[1]), _pathname(form[2], including, src, item))
    raise src.error(f"expected, after #. in :include, one of the pathname idioms ({_IDIOMS}), found "
                    f"{format_term(form)}: read-time evaluation is refused otherwise", form if type(form) is tuple
                    else item, cls=ShopDomainError)


def _merge(pathname: str, default: str) -> str:
    """Common Lisp's ``merge-pathnames`` on POSIX paths: what PATHNAME lacks comes from DEFAULT.

    A relative directory is taken from the default's directory; a missing
    type (``"axioms"``) is the default's (``.lisp``).
    """
    given, base = PurePosixPath(pathname), PurePosixPath(default)
    merged = given if given.is_absolute() else base.parent / given
    if not given.suffix and given.name and base.suffix:
        merged = merged.with_suffix(base.suffix)
    return str(merged)
