"""What the operator's dashboard costs a fleet's robots: their messages and CPU, with it open against without.

Each run is a real fleet (world, workstation, one capped process per robot)
delivering the same boxes.  "with" serves the dashboard from the runner and
keeps a page's event stream open the whole run (a separate process reading
``/events``, as a browser would); "without" has neither.  Printed per
simulated second, medians over ``--repeats`` runs:

  * messages the robots sent the coordinator, and their bytes;
  * CPU of the robot processes (summed), and of the runner (which serves
    the page);
  * the fleet's speed (simulated seconds per wall second).

Run: python benchmarks/dashboard.py [--robots 2] [--boxes 4] [--repeats 3]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

_READER = ("import sys, urllib.request\n"
           "with urllib.request.urlopen(sys.argv[1] + 'events') as s:\n"
           "    for _ in s: pass\n")


def one(robots: int, boxes: int, dashboard: bool) -> dict[str, float]:
    import psutil

    import warehouse_maps as wm
    from robot.fleet.coordinator import Coordinator
    from robot.fleet.dashboard import fleet_dashboard
    from robot.fleet.hub import FleetHub
    from robot.fleet.runner import FleetConfig, run_fleet

    seen: dict[str, Any] = {"cpu": {}, "coordinator": None}
    reader: list[subprocess.Popen[bytes]] = []

    async def measure(hub: FleetHub, coordinator: Coordinator) -> None:
        seen["coordinator"] = coordinator
        seen["runner_cpu0"] = time.process_time()
        members = [p for p in psutil.Process().children(recursive=True)
                   if "robot.fleet.member" in " ".join(p.cmdline())]
        queue = hub.subscribe(size=4)
        while True:
            await queue.get()
            for p in members:
                try:
                    t = p.cpu_times()
                    seen["cpu"][p.pid] = t.user + t.system
                except psutil.Error:
                    pass
            seen["runner_cpu"] = time.process_time() - seen["runner_cpu0"]

    async def attach(hub: FleetHub, coordinator: Coordinator) -> None:
        if not dashboard:
            await measure(hub, coordinator)
            return
        urls: list[str] = []
        listening = asyncio.Event()

        def announce(url: str) -> None:
            urls.append(url)
            listening.set()

        server = asyncio.ensure_future(fleet_dashboard("127.0.0.1:0", wm.load_map("warehouse"), announce)(
            hub, coordinator))
        await listening.wait()
        reader.append(subprocess.Popen([sys.executable, "-c", _READER, urls[0]], stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL))
        try:
            await measure(hub, coordinator)
        finally:
            server.cancel()

    config = FleetConfig(robots=robots, boxes=boxes, view="quiet")
    try:
        result = asyncio.run(run_fleet(config, attach))
    finally:
        for proc in reader:
            proc.kill()
            proc.wait()
    if not result.ok:
        raise SystemExit(f"the fleet failed: {result.failure}")
    coordinator = seen["coordinator"]
    received = [r for r in coordinator.log.records if r.direction == "in"]
    sim = result.sim_time_s
    return {"msgs": coordinator.log.received / sim, "bytes": sum(len(r.text) + 1 for r in received)
            / max(1, len(received)) * coordinator.log.received / sim,
            "robot_cpu_ms": 1000 * sum(seen["cpu"].values()) / sim,
            "runner_cpu_ms": 1000 * seen.get("runner_cpu", 0.0) / sim, "speed": result.speed}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int, default=2)
    p.add_argument("--boxes", type=int, default=4)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    import os

    print(f"dashboard cost: {args.robots} robots, {args.boxes} boxes on warehouse, {args.repeats} repeats (medians); "
          f"load average {os.getloadavg()[0]:.1f} at the start")
    print(f"{'':8} {'msgs/sim s':>11} {'bytes/sim s':>12} {'robots CPU ms/sim s':>20} {'runner CPU ms/sim s':>20} "
          f"{'speed':>7}")
    rows = {}
    for mode in ("without", "with"):
        runs = [one(args.robots, args.boxes, mode == "with") for _ in range(args.repeats)]
        rows[mode] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        m = rows[mode]
        print(f"{mode:8} {m['msgs']:11.2f} {m['bytes']:12.0f} {m['robot_cpu_ms']:20.2f} {m['runner_cpu_ms']:20.2f} "
              f"{m['speed']:6.1f}x")
    w, wo = rows["with"], rows["without"]
    print(f"with / without: robots' messages {w['msgs'] / wo['msgs']:.2f}, robots' CPU "
          f"{w['robot_cpu_ms'] / wo['robot_cpu_ms']:.2f}, runner CPU {w['runner_cpu_ms'] / wo['runner_cpu_ms']:.2f}")


if __name__ == "__main__":
    main()
