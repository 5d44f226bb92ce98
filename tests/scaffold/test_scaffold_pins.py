"""What CI installs is pinned, so a new release of a tool cannot turn a green tree red by itself."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _name(requirement: str) -> str:
    """The distribution name of a requirement string, normalised as pip compares names."""
    match = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement.strip())
    assert match, f"not a requirement: {requirement!r}"
    return re.sub(r"[-_.]+", "-", match.group(0)).lower()


def _pins() -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        assert sep and version.strip(), f"constraints.txt: expected NAME==VERSION, found {line!r}"
        pins[_name(name)] = version.strip()
    return pins


def _project() -> dict[str, object]:
    with (ROOT / "pyproject.toml").open("rb") as fh:
        return tomllib.load(fh)["project"]  # type: ignore[no-any-return]


def test_every_direct_dependency_and_extra_is_pinned_in_constraints() -> None:
    project = _project()
    wanted = list(project["dependencies"])  # type: ignore[call-overload]
    for extra in project["optional-dependencies"].values():  # type: ignore[attr-defined]
        wanted += extra
    pins = _pins()
    missing = sorted({_name(r) for r in wanted} - set(pins))
    assert not missing, f"constraints.txt has no pin for {missing}"


def test_lint_and_type_checkers_are_exact_in_the_test_extra() -> None:
    test_extra = _project()["optional-dependencies"]["test"]  # type: ignore[index]
    pins = _pins()
    for tool in ("ruff", "mypy"):
        spec = [r for r in test_extra if _name(r) == tool]
        assert len(spec) == 1 and "==" in spec[0], f"the test extra should pin {tool} exactly, found {spec}"
        assert spec[0].split("==", 1)[1] == pins[tool], f"{tool}: test extra and constraints.txt disagree"


def test_ci_and_readme_install_through_the_constraints() -> None:
    ci = (ROOT / ".ci" / "run").read_text()
    installs = [line for line in ci.splitlines() if "pip install" in line]
    assert installs and all("-c constraints.txt" in line for line in installs), installs
    readme = (ROOT / "README.md").read_text()
    assert "python -m pip install -q -c constraints.txt -e '.[test]'" in readme
    assert "pip==" in (ROOT / "constraints.txt").read_text()  # pip itself does not float either


def test_the_build_backend_is_pinned_too() -> None:
    """pip builds in an isolated environment that constraints.txt does not reach: the pins live in pyproject."""
    with (ROOT / "pyproject.toml").open("rb") as fh:
        requires = tomllib.load(fh)["build-system"]["requires"]
    assert requires and all("==" in r for r in requires), f"expected exact build requirements, found {requires}"
