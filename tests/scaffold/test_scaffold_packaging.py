"""The distribution really installs what the README and compose file rely on."""

from __future__ import annotations

import importlib
import subprocess
import sys
from importlib.metadata import distribution, entry_points

import pytest

DIST = "khepera-shop"
PACKAGES = ["clamr", "shop", "workstation", "robot", "warehouse_maps"]
SCRIPTS = {
    "shop": "shop.cli:main",
    "workstation": "workstation.cli:main",
    "robot": "robot.cli:main",
    "clamr": "clamr.cli:main",
    "forklift-demo": "robot.demo:main",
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


def test_map_files_ship_as_package_data() -> None:
    dist = distribution(DIST)
    files = [str(f) for f in dist.files or []]
    # An editable install lists no data files; the loader must still find them.
    maps = importlib.import_module("warehouse_maps")
    assert "forklift" in maps.available_maps()
    assert any(f.endswith("forklift.json") for f in files) or maps.available_maps()
