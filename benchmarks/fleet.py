"""A fleet of forklifts on the larger map: throughput and simulation speed by fleet size and planning.

For 1, 2, 3 and 4 robots on the ``warehouse`` map, with joint planning (one
plan for the whole fleet) and with individual planning (contract net; each
robot plans its own task, coupled only by reservations), each run a real
fleet (world, workstation, one capped process per robot, over loopback)
delivering the same truck of boxes, prints:

  * boxes delivered per simulated minute (from the world's start to the last
    delivery);
  * the simulation's speed: simulated seconds per wall second over the same
    span (start-up of the processes excluded), and the CPU all the fleet's
    processes used per simulated second over it (what two free cores would
    allow: 2 / that, times real time);
  * robot-robot contacts and deadlocks.

Each figure is the median over ``--repeats`` runs.  Goals (issue 16):
throughput grows with the fleet; nothing collides; the 4-robot world runs at
20x real time or better on a 2-core machine.

Run: python benchmarks/fleet.py [--boxes 8] [--repeats 3] [--robots 1,2,3,4] [--planning joint,individual]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

SPEED_GOAL = 20.0


def one(robots: int, boxes: int, planning: str, seed: int, lag: int) -> dict[str, float]:
    from robot.fleet.runner import FleetConfig, run_fleet

    result = asyncio.run(run_fleet(FleetConfig(robots=robots, boxes=boxes, planning=planning, seed=seed,
                                               view="quiet", lag=lag)))
    if not result.ok:
        tail = "\n".join(result.events[-15:])
        raise SystemExit(f"run failed ({robots} robots, {planning}): {result.failure}\n{tail}")
    return {
        "boxes_per_min": result.boxes_per_minute,
        "sim_s": result.sim_time_s,
        "speed": result.speed,
        "cpu_per_sim_s": (result.sim_cpu_s if result.sim_cpu_s is not None else result.cpu_s)
        / max(result.sim_time_s, 1e-9),
        "contacts": float(result.contacts),
        "deadlocks": float(result.deadlocks),
        "waits": float(sum(r.waits for r in result.robots.values())),
        "wall_s": result.wall_time_s,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--boxes", type=int, default=8)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--robots", default="1,2,3,4")
    p.add_argument("--planning", default="joint,individual")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--lag", type=int, default=0, choices=(0, 1))
    args = p.parse_args(argv)
    sizes = [int(n) for n in args.robots.split(",")]
    modes = args.planning.split(",")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"fleet benchmark: warehouse map, {args.boxes} boxes (seed {args.seed}), lockstep lag {args.lag}, "
          f"{args.repeats} repeats (medians); {os.cpu_count()} CPUs, load average {load:.1f} at the start")
    header = (f"{'planning':<11}{'robots':>6}{'boxes/min':>11}{'sim s':>8}{'speed':>8}{'CPU/sim s':>11}"
              f"{'contacts':>9}{'deadlocks':>10}{'waits':>6}{'wall s':>8}")
    print(header)
    table: dict[tuple[str, int], dict[str, float]] = {}
    for mode in modes:
        for n in sizes:
            runs = [one(n, args.boxes, mode, args.seed, args.lag) for _ in range(args.repeats)]
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            med["contacts"] = max(r["contacts"] for r in runs)
            med["deadlocks"] = max(r["deadlocks"] for r in runs)
            table[(mode, n)] = med
            print(f"{mode:<11}{n:>6}{med['boxes_per_min']:>11.2f}{med['sim_s']:>8.1f}{med['speed']:>7.1f}x"
                  f"{med['cpu_per_sim_s']:>10.3f}s{int(med['contacts']):>9}{int(med['deadlocks']):>10}"
                  f"{med['waits']:>6.0f}{med['wall_s']:>8.1f}", flush=True)
    print()
    grows = all(table[(m, a)]["boxes_per_min"] < table[(m, b)]["boxes_per_min"]
                for m in modes for a, b in zip(sizes, sizes[1:]))
    no_contact = all(v["contacts"] == 0 for v in table.values())
    no_deadlock = all(v["deadlocks"] == 0 for v in table.values())
    biggest = max(sizes)
    fast = all(table[(m, biggest)]["speed"] >= SPEED_GOAL for m in modes)
    for mode in modes:
        if (mode, biggest) in table and (mode, min(sizes)) in table:
            ratio = table[(mode, biggest)]["boxes_per_min"] / table[(mode, min(sizes))]["boxes_per_min"]
            print(f"{mode}: {biggest} robots move {ratio:.2f}x the boxes per simulated minute of {min(sizes)}")
    for n in sizes:
        if all((m, n) in table for m in ("joint", "individual")):
            ratio = table[("joint", n)]["boxes_per_min"] / table[("individual", n)]["boxes_per_min"]
            print(f"{n} robots: joint / individual throughput {ratio:.2f}")
    print(f"goals: throughput grows with the fleet: {'met' if grows else 'NOT met'}; nothing collides: "
          f"{'met' if no_contact else 'NOT met'}; no deadlock: {'met' if no_deadlock else 'NOT met'}; "
          f"{biggest}-robot world at >= {SPEED_GOAL:.0f}x real time: {'met' if fast else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
