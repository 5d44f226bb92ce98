"""docker-compose.yml checked statically: no Docker engine runs on our machines."""

from __future__ import annotations

from importlib.metadata import distribution
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def compose() -> dict:
    data = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    assert isinstance(data, dict)
    return data


def installed_scripts() -> set[str]:
    return {ep.name for ep in distribution("khepera-shop").entry_points if ep.group == "console_scripts"}


def test_compose_has_a_workstation_and_a_robot() -> None:
    services = compose()["services"]
    assert {"workstation", "robot"} <= set(services)


def test_every_service_command_is_an_installed_entry_point() -> None:
    scripts = installed_scripts()
    for name, service in compose()["services"].items():
        if not str(service.get("image", "")).startswith("khepera-shop"):
            continue  # another project's image (HAProxy) runs its own entry point
        command = service["command"]
        assert isinstance(command, list), f"{name}: command must be a list (no shell parsing)"
        assert command[0] in scripts, f"{name} runs {command[0]!r}, which the distribution does not install"


def test_robot_is_capped_like_a_korebot_and_finds_the_workstation_by_name() -> None:
    services = compose()["services"]
    robot = services["robot"]
    assert robot["mem_limit"] == "128m"
    command = robot["command"]
    assert command[command.index("--workstation") + 1].split(":")[0] == "workstation"
    assert "workstation" in robot["depends_on"]
    assert command[command.index("--mem-limit") + 1] == "128M"


def test_sbcl_profile_mounts_shop2_read_only() -> None:
    service = compose()["services"]["workstation-sbcl"]
    assert service["profiles"] == ["sbcl"]
    assert any(volume.endswith(":/opt/shop2:ro") for volume in service["volumes"])
    assert "sbcl" in service["command"]


def test_dockerfile_targets_exist_for_every_built_service() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    targets = [service["build"]["target"] for service in compose()["services"].values() if service.get("build")]
    # Without a built service the loop below would check nothing: base and sbcl images are both built here.
    assert {"base", "sbcl"} <= set(targets)
    for target in targets:
        assert f" AS {target}" in dockerfile
