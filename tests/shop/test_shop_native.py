"""The compiled planner core (mypyc) against the pure-Python one, and which one a process loads.

setup.py compiles ``shop.native.CORE`` from the same sources; these tests
check that the two builds find the same plans with the same expansions and
inferences (``native_plans.py`` run under each), that a process loads the
compiled build only while every core source is the one it was compiled from,
and that ``SHOP_PURE_PYTHON=1`` gives the source.  Without a compiled build
(no C compiler at install time, say) the comparisons skip, saying why.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import shop
import shop.planner
from shop import native

HERE = Path(__file__).resolve().parent
STATUS = native.status()
needs_compiled = pytest.mark.skipif(not STATUS.compiled, reason=f"the core is not compiled here: {STATUS.reason}")


def _python(code: str, cwd: Path, **env: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300,
                         env={**os.environ, **env}, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_the_status_says_which_build_is_loaded_and_it_is_the_one_loaded() -> None:
    loaded = Path(shop.planner.__file__)
    assert STATUS.reason
    if STATUS.compiled:
        assert loaded.suffix in (".so", ".pyd"), loaded
        assert "compiled by mypyc" in STATUS.reason
    else:
        assert loaded.suffix == ".py", loaded
        assert STATUS.reason.startswith("pure Python: ")


def test_shop_pure_python_loads_every_core_module_from_its_source() -> None:
    code = ("import shop, sys\n"
            "from shop import native\n"
            "import shop.planner\n"
            "print(native.status().compiled, native.status().reason)\n"
            "print(*sorted({sys.modules[m].__file__.rsplit('.', 1)[1] for m in native.CORE}))")
    first, second = _python(code, HERE, SHOP_PURE_PYTHON="1").splitlines()
    assert first == "False pure Python: SHOP_PURE_PYTHON is set"
    assert second == "py"


@needs_compiled
def test_the_compiled_and_the_pure_python_core_find_the_same_plans() -> None:
    compiled = json.loads(_python("import runpy, sys; sys.argv = ['native_plans.py']; "
                                  "runpy.run_path('native_plans.py', run_name='__main__')", HERE))
    pure = json.loads(_python("import runpy, sys; sys.argv = ['native_plans.py']; "
                              "runpy.run_path('native_plans.py', run_name='__main__')", HERE, SHOP_PURE_PYTHON="1"))
    assert compiled.pop("status") is True and pure.pop("status") is False
    assert sorted(compiled) == sorted(pure) and len(compiled) >= 5
    differ = [name for name in compiled if compiled[name] != pure[name]]
    assert differ == [], f"the builds disagree on {differ}: compiled {compiled[differ[0]]} pure {pure[differ[0]]}"


def _copy_of_the_package(tmp_path: Path) -> Path:
    """This shop package, compiled modules and all, copied into TMP_PATH (imported from there by cwd)."""
    src = Path(shop.__file__).parent
    shutil.copytree(src, tmp_path / "shop", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


@needs_compiled
def test_a_core_source_edited_after_the_build_is_loaded_from_source_with_the_rest_of_the_core(
        tmp_path: Path) -> None:
    root = _copy_of_the_package(tmp_path)
    code = ("import shop, shop.planner, shop.tasknet\n"
            "s = shop.native.status()\n"
            "print(s.compiled, shop.planner.__file__.rsplit('.', 1)[1], shop.tasknet.__file__.rsplit('.', 1)[1])\n"
            "print(s.reason)\n"
            "print(shop.planner.__file__)\n")
    compiled, _reason, where = _python(code, root).splitlines()
    assert compiled == "True so so" and Path(where).is_relative_to(root)       # the copy, as built
    with (root / "shop" / "tasknet.py").open("a", encoding="utf-8") as f:
        f.write("\nEDITED_AFTER_THE_BUILD: Any = True\n")
    compiled, reason, _where = _python(code + "print(shop.tasknet.EDITED_AFTER_THE_BUILD)\n", root).splitlines()[:3]
    assert compiled == "False py py"            # all or none: the planner from source too
    assert reason == "pure Python: shop.tasknet changed since the build (reinstall to compile again)"


@needs_compiled
def test_a_build_without_its_record_is_not_trusted(tmp_path: Path) -> None:
    root = _copy_of_the_package(tmp_path)
    (root / "shop" / native.BUILD_RECORD).unlink()
    out = _python("import shop, shop.planner; print(shop.native.status().reason); print(shop.planner.__file__)",
                  root).splitlines()
    assert out[0] == f"pure Python: compiled modules without a readable {native.BUILD_RECORD}"
    assert out[1].endswith("planner.py")


def test_the_build_record_names_every_core_source_it_hashed() -> None:
    hashes: dict[str, Any] = native.source_hashes()
    assert sorted(hashes) == sorted(native.CORE) and all(len(h) == 64 for h in hashes.values())
    if STATUS.compiled:
        record = json.loads((Path(shop.__file__).parent / native.BUILD_RECORD).read_text(encoding="utf-8"))
        assert record["sources"] == hashes


_DEEP = """
import shop, sys, threading
n = int(sys.argv[1])
dom = shop.read_library(['''(defdomain deep ((:operator (!noop) () () ())
   (:- (reach ?x ?z) ((next ?x ?z)) ((next ?x ?y) (reach ?y ?z)))
   (:method (check-reach ?x ?z) ((reach ?x ?z)) ((!noop)))))'''], check=False).domains["DEEP"]
facts = " ".join(f"(next n{i} n{i + 1})" for i in range(n))
prob = shop.read_problems(f"(defproblem p deep ({facts}) ((check-reach n0 n{n})))")["P"]
def go():
    try:
        print("plans", len(shop.find_plans(dom, prob).plans))
    except RecursionError:
        print("RecursionError")
t = threading.Thread(target=go)
t.start()
t.join()
"""


@pytest.mark.parametrize("links", [300, 20000])
def test_a_proof_deeper_than_the_stack_raises_recursion_error_instead_of_killing_the_process(links: int) -> None:
    # One axiom expansion per fact of the chain: compiled, such a recursion runs on the C stack, which
    # Python's recursion limit does not watch; the prover counts its levels against the thread's stack
    # (shop.stack) and raises RecursionError before it overflows (a segmentation fault).
    out = subprocess.run([sys.executable, "-c", _DEEP, str(links)], cwd=HERE, capture_output=True, text=True,
                         timeout=300, check=False)
    assert out.returncode == 0, f"the planner's process died ({out.returncode}): {out.stderr[-2000:]}"
    assert out.stdout.strip() == ("plans 1" if links == 300 else "RecursionError"), out.stdout + out.stderr[-2000:]


def test_an_extension_an_older_build_left_for_a_module_no_longer_compiled_is_never_loaded(tmp_path: Path) -> None:
    # an extension file of a module not in CORE (shop.terms, never compiled: as if an older build had
    # compiled it) must not stand in for the source
    import importlib.machinery

    assert "shop.terms" not in native.CORE
    root = _copy_of_the_package(tmp_path)
    stray = root / "shop" / ("terms" + importlib.machinery.EXTENSION_SUFFIXES[0])
    stray.write_bytes(b"not an extension module")
    out = _python("import shop, shop.terms; print(shop.terms.__file__)", root).splitlines()
    assert out == [str(root / "shop" / "terms.py")]
