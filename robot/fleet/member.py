"""A fleet member: one robot process, memory-capped, whose body is in the world process.

``python -m robot.fleet.member --robot-id robot2 --fleet robot1,robot2 --world H:P --coordinator H:P --workstation H:P``

The robot is the single-robot agent's INTERRAP layers (BBL, LPL, CPL) with
a World Interface that is a link to the world (:mod:`robot.world.remote`)
and a Cooperative Planning Layer that works with the fleet's coordinator:
it bids on announced tasks (:mod:`robot.cpl.contract`), reserves its
routes (:mod:`robot.cpl.reservations`), reports its STATUS (its lease) and
carries out the tasks it is given, planning them with the workstation or
with the steps of the joint plan they came with.  Between jobs it keeps
ticking, standing still, so that the world's time goes on for the others.

Exit status: 0 after the coordinator's SHUTDOWN, 1 when a link is lost,
2 for bad input, 3 out of memory under the cap.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..caps import DEFAULT_MEM_LIMIT_BYTES, apply_memory_cap, format_mib, parse_size, peak_rss_bytes
from ..errors import CommsError, ResourceCapError, RobotError, WorldLinkError

__all__ = ["MemberConfig", "main", "build_parser"]

THREAD_STACK_BYTES = 512 * 1024


@dataclass(frozen=True)
class MemberConfig:
    robot_id: str
    fleet: tuple[str, ...]
    world: str
    coordinator: str
    workstation: str | None = None
    map_name: str = "warehouse"
    domain: str = "fleet"
    bindings_path: Path | None = None
    reserve: bool = True
    status_every_s: float = 0.5
    view: str = "plain"
    give_up_after_s: float = 20.0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m robot.fleet.member",
                                description="One robot of a fleet: its body in the world process, its mind here.")
    p.add_argument("--robot-id", required=True)
    p.add_argument("--fleet", required=True, help="comma-separated ids of every robot in the fleet (their homes)")
    p.add_argument("--world", required=True, metavar="HOST:PORT", help="the world process")
    p.add_argument("--coordinator", required=True, metavar="HOST:PORT", help="the fleet's coordinator")
    p.add_argument("--workstation", metavar="HOST:PORT", help="the planning workstation")
    p.add_argument("--map", default="warehouse")
    p.add_argument("--domain", default="fleet")
    p.add_argument("--bindings", type=Path, metavar="FILE", help="the domain's binding file (default: shipped one)")
    p.add_argument("--mem-limit", default=None, metavar="SIZE", help="address-space cap (default 128M; 'none')")
    p.add_argument("--no-reserve", action="store_true",
                   help="drive without reserving routes (for experiments: robots then meet head-on)")
    p.add_argument("--view", choices=("plain", "quiet"), default="plain", help="progress lines on stderr")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        limit = None if (args.mem_limit or "").lower() in ("none", "off") else (
            parse_size(args.mem_limit) if args.mem_limit else DEFAULT_MEM_LIMIT_BYTES)
        threading.stack_size(THREAD_STACK_BYTES)
        cap = apply_memory_cap(limit)
    except ResourceCapError as exc:
        print(f"{args.robot_id}: error: {exc}", file=sys.stderr)
        return 2
    config = MemberConfig(args.robot_id, tuple(r for r in args.fleet.split(",") if r), args.world, args.coordinator,
                          args.workstation, args.map, args.domain, args.bindings, not args.no_reserve,
                          view=args.view)
    try:
        status = asyncio.run(_run(config))
    except MemoryError:
        print(f"{config.robot_id}: error: out of memory under the {format_mib(cap.soft_bytes)} cap", file=sys.stderr)
        return 3
    except (WorldLinkError, CommsError) as exc:
        print(f"{config.robot_id}: stopped: {exc}", file=sys.stderr)
        return 1
    except RobotError as exc:
        print(f"{config.robot_id}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print(f"{config.robot_id}: peak RSS {format_mib(peak_rss_bytes())} (address-space cap "
          f"{format_mib(cap.soft_bytes)})", flush=True)
    return status


async def _run(config: MemberConfig) -> int:
    from .agent import FleetMember  # the robot's layers: imported under the cap

    member = FleetMember(config)
    try:
        return await member.run()
    finally:
        await member.close()


if __name__ == "__main__":
    raise SystemExit(main())
