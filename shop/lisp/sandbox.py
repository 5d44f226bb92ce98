"""What the sandbox refuses, and why.

Lisp code in domain and helper files may compute, but it may not reach
outside the run: no files or streams, no programs or host internals, no
evaluation of data (``eval``, ``compile``, ``coerce`` of a lambda list),
no package tricks (``intern``, ``find-symbol``, changing ``*package*``), no
reader changes or read-time evaluation.  A refused operator named in the
code is refused when the code is compiled, before anything runs, with the
file, line and column of the form; one reached only at run time (a symbol
passed to ``funcall``) is refused when it is called.  Symbols of system
packages (``sb-ext:``, ``uiop:``...) are refused by the reader.

Package set-up forms at top level (``in-package``, ``defpackage``,
``use-package``, ``export``, ``import``, ``shadow``) change nothing for the
interpreter, which has one namespace, and are ignored there; anywhere else
they are refused.
"""

from __future__ import annotations

__all__ = ["refusal", "REFUSED", "REFUSED_VARIABLES", "PACKAGE_SETUP"]

_IO = "it does file or stream I/O, which the sandbox does not allow"
_PROGRAM = "it reaches the host system (programs, the Lisp image, the debugger), which the sandbox does not allow"
_EVAL = "it evaluates data as code, which the sandbox does not allow"
_PACKAGE = "it inspects or changes packages, which the sandbox does not allow"
_READER = "it changes or runs the Lisp reader, which the sandbox does not allow"
_BLOCK = "it blocks the planner, which the sandbox does not allow"
_GLOBAL = "it sets or binds a variable or function named by a run-time symbol, which the sandbox does not allow"

REFUSED: dict[str, str] = {}

for _name in ("OPEN", "CLOSE", "WITH-OPEN-FILE", "WITH-OPEN-STREAM", "LOAD", "COMPILE-FILE", "DELETE-FILE",
              "RENAME-FILE", "PROBE-FILE", "DIRECTORY", "ENSURE-DIRECTORIES-EXIST", "FILE-WRITE-DATE",
              "FILE-AUTHOR", "FILE-LENGTH", "FILE-POSITION", "FILE-STRING-LENGTH", "TRUENAME", "READ", "READ-LINE",
              "READ-CHAR", "READ-CHAR-NO-HANG", "UNREAD-CHAR", "PEEK-CHAR", "READ-BYTE", "WRITE-BYTE",
              "READ-SEQUENCE", "WRITE-SEQUENCE", "READ-PRESERVING-WHITESPACE", "READ-DELIMITED-LIST",
              "READ-FROM-STRING", "LISTEN", "CLEAR-INPUT", "MAKE-PATHNAME", "PATHNAME", "PARSE-NAMESTRING",
              "MERGE-PATHNAMES", "NAMESTRING", "FILE-NAMESTRING", "DIRECTORY-NAMESTRING", "ENOUGH-NAMESTRING",
              "USER-HOMEDIR-PATHNAME", "TRANSLATE-PATHNAME", "LOGICAL-PATHNAME", "DRIBBLE", "ED", "INSPECT",
              "MAKE-STRING-INPUT-STREAM", "WITH-INPUT-FROM-STRING", "MAKE-ECHO-STREAM", "MAKE-TWO-WAY-STREAM",
              "MAKE-CONCATENATED-STREAM", "MAKE-SYNONYM-STREAM", "OPEN-STREAM-P", "STREAM-EXTERNAL-FORMAT",
              "Y-OR-N-P", "YES-OR-NO-P"):
    REFUSED[_name] = _IO

for _name in ("RUN-PROGRAM", "QUIT", "EXIT", "GC", "GETENV", "POSIX-GETENV", "REQUIRE", "PROVIDE",
              "DISASSEMBLE", "TRACE", "UNTRACE", "STEP", "BREAK", "INVOKE-DEBUGGER", "ROOM", "DESCRIBE",
              "APROPOS", "APROPOS-LIST", "DOCUMENTATION", "SAVE-LISP-AND-DIE", "INVOKE-RESTART", "MAKE-THREAD"):
    REFUSED[_name] = _PROGRAM

REFUSED["SLEEP"] = _BLOCK

for _name in ("EVAL", "COMPILE", "MACROEXPAND", "MACROEXPAND-1", "MACRO-FUNCTION", "COMPILER-MACRO-FUNCTION",
              "LOAD-TIME-VALUE", "PROGV", "FUNCTION-LAMBDA-EXPRESSION"):
    REFUSED[_name] = _EVAL

for _name in ("SET", "MAKUNBOUND", "FMAKUNBOUND", "(SETF SYMBOL-VALUE)", "(SETF SYMBOL-FUNCTION)",
              "(SETF FDEFINITION)", "(SETF MACRO-FUNCTION)", "SYMBOL-PLIST", "(SETF SYMBOL-PLIST)", "GET",
              "(SETF GET)", "REMPROP", "PROCLAIM"):
    REFUSED[_name] = _GLOBAL

PACKAGE_SETUP = frozenset({"IN-PACKAGE", "DEFPACKAGE", "USE-PACKAGE", "UNUSE-PACKAGE", "EXPORT", "UNEXPORT",
                           "IMPORT", "SHADOW", "SHADOWING-IMPORT"})

for _name in ("INTERN", "FIND-SYMBOL", "UNINTERN", "MAKE-PACKAGE", "DELETE-PACKAGE", "RENAME-PACKAGE",
              "FIND-PACKAGE", "FIND-ALL-SYMBOLS", "LIST-ALL-PACKAGES", "PACKAGE-NAME", "PACKAGE-NICKNAMES",
              "SYMBOL-PACKAGE", "PACKAGE-USE-LIST", "PACKAGE-USED-BY-LIST", "PACKAGE-SHADOWING-SYMBOLS",
              "DO-SYMBOLS", "DO-EXTERNAL-SYMBOLS", "DO-ALL-SYMBOLS", "WITH-PACKAGE-ITERATOR",
              *PACKAGE_SETUP):
    REFUSED[_name] = _PACKAGE

for _name in ("SET-MACRO-CHARACTER", "GET-MACRO-CHARACTER", "SET-DISPATCH-MACRO-CHARACTER",
              "GET-DISPATCH-MACRO-CHARACTER", "MAKE-DISPATCH-MACRO-CHARACTER", "SET-SYNTAX-FROM-CHAR",
              "COPY-READTABLE", "READTABLE-CASE"):
    REFUSED[_name] = _READER

REFUSED_VARIABLES: dict[str, str] = {
    "*PACKAGE*": _PACKAGE,
    "*READTABLE*": _READER,
    "*READ-EVAL*": _READER,
    "*READ-BASE*": _READER,
    "*READ-DEFAULT-FLOAT-FORMAT*": _READER,
    "*STANDARD-INPUT*": _IO,
    "*TERMINAL-IO*": _IO,
    "*QUERY-IO*": _IO,
    "*DEBUG-IO*": _IO,
    "*DEBUGGER-HOOK*": _PROGRAM,
    "*FEATURES*": _PROGRAM,
    "*MODULES*": _PROGRAM,
    "*LOAD-PATHNAME*": _IO,
    "*LOAD-TRUENAME*": _IO,
    "*COMPILE-FILE-PATHNAME*": _IO,
    "*DEFAULT-PATHNAME-DEFAULTS*": _IO,
}


def refusal(name: str) -> str | None:
    """Why the operator NAME is refused, or None when it is not."""
    return REFUSED.get(name)
