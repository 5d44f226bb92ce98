"""``(:include NAME #.(merge-pathnames "file" (or *compile-file-truename* *load-truename*)))`` (issue 28, item 3).

``data/include_paths/main.lisp`` includes two parts by paths computed at
read time, one beside it, one in a subdirectory and without its type, as
SHOP2's partitioned UMT2 test domain does. The recorded plan (``p1.plan``)
is the real SHOP2's: it is re-asked of SHOP2 under SBCL through the
workstation's ``sbcl`` backend, which loads the file as SHOP2's example
systems do (the oracle script reads files without binding the truenames).
Our planner must give it through ``python -m shop``'s defaults and the
embedded backend. Read-time evaluation stays refused for anything else,
and a computed path never leaves the including file's directory.
"""

from __future__ import annotations

import asyncio
import os
import shutil
from pathlib import Path
from typing import Any

import pytest
from shop_recorded import recorded_steps, shop_cli, workstation_plan

from shop import ShopError, read_library
from workstation.sbcl_image import sbcl_available

DATA = Path(__file__).resolve().parent / "data" / "include_paths"
SBCL_OK, SBCL_WHY = sbcl_available()
RECORDED = recorded_steps((DATA / "p1.plan").read_text())


def test_python_m_shop_gives_shop2s_plan() -> None:
    done = shop_cli(DATA / "main.lisp", DATA / "problem.lisp", "p1", cwd=Path("/"))
    assert done.returncode == 0, done.stderr
    assert done.stdout == (DATA / "p1.plan").read_text()


async def _plan(planner: str, domains: Path) -> list[Any]:
    return await workstation_plan(domains, domain="split", problem="p1",
                                  state=[("at", "box1", "dock"), ("link", "dock", "shelf")],
                                  tasks=[("deliver", "box1")], request_id="inc-1", planner=planner,
                                  timeout_s=120.0, read_timeout_s=180.0)


@pytest.mark.parametrize("planner", [
    "embedded", pytest.param("sbcl", marks=pytest.mark.skipif(not SBCL_OK, reason=f"SBCL unavailable: {SBCL_WHY}"))])
def test_the_workstation_gives_shop2s_plan(planner: str, tmp_path: Path) -> None:
    domains = tmp_path / "domains"
    shutil.copytree(DATA, domains, ignore=shutil.ignore_patterns("*.plan", "problem.lisp"))
    assert asyncio.run(_plan(planner, domains)) == RECORDED


def _include(tmp_path: Path, form: str) -> str:
    domain = tmp_path / "d.lisp"
    domain.write_text(f"(defdomain d\n  ((:operator (!a) () () ())\n   (:include part {form})))\n", encoding="utf-8")
    (tmp_path / "part.lisp").write_text("(defdomain part ((:operator (!b) () () ())))\n", encoding="utf-8")
    with pytest.raises(ShopError) as caught:
        read_library([domain])
    return str(caught.value)


def test_any_other_read_time_form_is_refused_where_it_is(tmp_path: Path) -> None:
    message = _include(tmp_path, '#.(progn (delete-file "x") "part.lisp")')
    assert message.startswith(f"{tmp_path / 'd.lisp'}:3:21: expected, after #. in :include, one of the pathname")
    assert "found (PROGN (DELETE-FILE \"x\") \"part.lisp\"): read-time evaluation is refused otherwise" in message
    message = _include(tmp_path, '#.(merge-pathnames (concatenate (quote string) "pa" "rt.lisp") *load-truename*)')
    assert ":3:21: expected, after #. in :include" in message


def test_a_computed_path_stays_in_the_including_files_directory(tmp_path: Path) -> None:
    inside = tmp_path / "inside"
    inside.mkdir()
    (tmp_path / "secret.lisp").write_text("(defdomain secret ((:operator (!s) () () ())))\n", encoding="utf-8")
    message = _include(inside, '#.(merge-pathnames "../secret.lisp" *load-truename*)')
    assert f"expected a file in {inside.resolve()} (the including file's directory)" in message
    assert f"found {tmp_path / 'secret.lisp'}, outside it" in message
    os.symlink(tmp_path / "secret.lisp", inside / "link.lisp")  # a link out is outside too
    message = _include(inside, '#.(merge-pathnames "link.lisp" *load-truename*)')
    assert "outside it" in message


def test_a_computed_path_needs_a_file_to_be_relative_to() -> None:
    text = '(defdomain d ((:include part #.(merge-pathnames "part.lisp" *load-truename*))))'
    with pytest.raises(ShopError, match=r"a path computed with #\. needs the including file's name"):
        read_library([text])
