"""docker-compose.yml checked statically: no Docker engine runs on our machines."""

from __future__ import annotations

import re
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


def test_every_service_that_runs_the_projects_image_can_build_it() -> None:
    """`docker compose up SERVICE` from a fresh machine must not look for an image nobody built."""
    services = compose()["services"]
    project = {name: s for name, s in services.items() if str(s.get("image", "")).startswith("khepera-shop")}
    assert {"workstation", "robot", "workstation-sbcl", "robot-sbcl"} <= set(project)
    for name, service in project.items():
        builders = [name, *service.get("depends_on", [])]
        assert any(services[b].get("build") and services[b].get("image") == service["image"] for b in builders), (
            f"{name} runs {service['image']} but neither it nor a service it depends on builds that image")


def compose_up_commands(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines()
            if re.match(r"\s*(#\s*)?docker compose\b.*\bup\b", line)]


def test_the_documented_compose_commands_end_when_the_robot_is_done() -> None:
    """Plain `docker compose up` keeps the workstation running after the job: every documented `up` says
    --abort-on-container-exit --exit-code-from ROBOT, naming a robot service of the profile it starts."""
    services = compose()["services"]
    for source in (ROOT / "README.md", ROOT / "docker-compose.yml", ROOT / "docs" / "robot.md"):
        commands = compose_up_commands(source.read_text())
        assert commands, f"{source.name} documents no `docker compose up`"
        for command in commands:
            assert "--abort-on-container-exit" in command, f"{source.name}: {command}"
            match = re.search(r"--exit-code-from (\S+)", command)
            assert match and match.group(1) in services, f"{source.name}: {command}"
            robot = services[match.group(1)]
            assert robot["command"][0] == "robot", f"{source.name}: {command}"
            profiles = robot.get("profiles", [])
            assert all(f"--profile {p}" in command for p in profiles), f"{source.name}: {command}"


def test_tls_profile_takes_certificates_from_a_volume_and_tokens_as_a_secret() -> None:
    data = compose()
    assert data["secrets"]["tokens"]["file"].endswith("/tokens")
    # The fleet's tokens are the workstation's; the robot is handed its own token only (issue 24).
    assert data["secrets"]["robot1_token"]["file"].endswith("/robot1.token")
    for name, secret in (("workstation-tls", "tokens"), ("robot-tls", "robot1_token")):
        service = data["services"][name]
        assert service["profiles"] == ["tls"] and service["secrets"] == [secret]
        assert any(volume.endswith(":/run/tls:ro") for volume in service["volumes"])
    ws = data["services"]["workstation-tls"]["command"]
    assert ws[ws.index("--tokens") + 1] == "/run/secrets/tokens" and "--tls-client-ca" in ws
    robot = data["services"]["robot-tls"]["command"]
    assert robot[robot.index("--token-file") + 1] == "/run/secrets/robot1_token"
    assert robot[robot.index("--workstation") + 1] == "workstation-tls:7777"
    assert "deploy/tls/out/" in (ROOT / ".gitignore").read_text()  # the keys made for it are never committed
