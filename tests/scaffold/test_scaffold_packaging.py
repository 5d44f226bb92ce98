"""The distribution really installs what the README and compose file rely on."""

from __future__ import annotations

import importlib
import importlib.resources
import json
import os
import subprocess
import sys
import warnings
from importlib.metadata import distribution, entry_points
from pathlib import Path

import pytest

DIST = "khepera-shop"
REPO = Path(__file__).resolve().parents[2]
PACKAGES = ["clamr", "shop", "workstation", "robot", "warehouse_maps"]
SCRIPTS = {
    "shop": "shop.cli:main",
    "workstation": "workstation.cli:main",
    "robot": "robot.cli:main",
    "clamr": "clamr.cli:main",
    "forklift-demo": "robot.demo:main",
    "fleet-demo": "robot.fleet.demo:main",
}


def installed_scripts() -> dict[str, str]:
    dist = distribution(DIST)
    return {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}


@pytest.mark.parametrize("name", PACKAGES)
def test_package_imports_and_declares_its_public_names(name: str) -> None:
    module = importlib.import_module(name)
    assert isinstance(module.__all__, (list, tuple))
    for public in module.__all__:
        assert hasattr(module, public), f"{name}.__all__ names {public!r}, which {name} lacks"


def test_distribution_declares_every_console_script() -> None:
    assert installed_scripts() == SCRIPTS


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_console_script_resolves_to_a_callable(script: str) -> None:
    (ep,) = [ep for ep in entry_points(group="console_scripts") if ep.name == script and ep.value == SCRIPTS[script]]
    assert callable(ep.load())


@pytest.mark.parametrize("name", ["clamr", "shop", "workstation", "robot"])
def test_each_package_runs_as_a_module(name: str) -> None:
    done = subprocess.run([sys.executable, "-m", name, "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "usage" in done.stdout.lower()


def wheel_package_data(root: Path) -> dict[str, set[str]]:
    """The data files setuptools would copy into a wheel, per package, from ``root/pyproject.toml``.

    Runs setuptools' own ``build_py`` file selection in-process (no build, no files
    written), so it is exact for ``[tool.setuptools.package-data]`` and fast.
    """
    from setuptools.config.pyprojecttoml import apply_configuration
    from setuptools.dist import Distribution

    here = os.getcwd()
    os.chdir(root)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dist = Distribution()
            apply_configuration(dist, str(root / "pyproject.toml"))
            # Only the declared package data: MANIFEST/VCS discovery would need an egg-info build.
            dist.include_package_data = False
            build_py = dist.get_command_obj("build_py")
            build_py.ensure_finalized()
            return {package: set(files) for package, _src, _build, files in build_py.data_files}
    finally:
        os.chdir(here)


def test_map_files_ship_as_package_data() -> None:
    # An editable install lists no data files, so ask setuptools what a built wheel would hold.
    on_disk = {f"maps/{p.name}" for p in (REPO / "warehouse_maps" / "maps").glob("*.json")}
    assert "maps/forklift.json" in on_disk
    shipped = wheel_package_data(REPO)
    in_wheel = shipped.get("warehouse_maps", set())
    assert on_disk <= in_wheel, f"map files not in the wheel: {on_disk - in_wheel}"
    # The loader finds them as package resources, not by a path into the source tree.
    maps = importlib.import_module("warehouse_maps")
    assert "forklift" in maps.available_maps()
    resource = importlib.resources.files("warehouse_maps").joinpath("maps", "forklift.json")
    assert resource.is_file() and json.loads(resource.read_text(encoding="utf-8"))
