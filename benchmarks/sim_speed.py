"""How fast and how small the simulated robot is on the paper's Fig. 9 run.

Prints, for the 19 POBs of Fig. 9 on the forklift map (node1 facing north to
node11 facing south, carrying block1), headless:
  * simulated seconds per wall second (median over repeats), with and without
    sensor noise and wheel slip;
  * the peak resident set size of a fresh process that loads the map, builds
    the world, runs the BBL queue and exits (the robot's world + BBL).
Goals: at least 100x real time; under 48 MiB peak RSS.

Run: python benchmarks/sim_speed.py [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

FIG9 = ["FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_RIGHT", "PICKUP", "TURN_RIGHT", "FOLLOW_LINE", "TURN_LEFT", "FOLLOW_LINE", "TURN_RIGHT", "FOLLOW_LINE",
        "TURN_LEFT", "FOLLOW_LINE", "TURN_LEFT", "PUTDOWN"]
SPEED_GOAL = 100.0
RSS_GOAL_MIB = 48.0


def run_once(seed: int | None) -> tuple[float, float, int, bool]:
    """One Fig. 9 run: (simulated s, wall s, physics steps, success)."""
    import warehouse_maps as wm
    from robot.bbl import BehaviourLayer
    from robot.world import NoiseConfig, World, WorldConfig

    noise = NoiseConfig.off() if seed is None else NoiseConfig.typical(seed)
    world = World(wm.load_map("forklift"), "robot1", config=WorldConfig(noise=noise))
    bbl = BehaviourLayer(world.interface)
    start = time.perf_counter()
    result = bbl.run(FIG9)
    wall = time.perf_counter() - start
    ok = result.ok and world.nearest_node()[0] == "node11" and world.box_place("block1") == "node11"
    return world.time_s, wall, world.steps, ok


def child() -> int:
    """Body of the RSS probe process: one run, then report peak RSS as JSON."""
    import resource

    sim, wall, steps, ok = run_once(None)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss   # KiB on Linux
    print(json.dumps({"ok": ok, "sim_s": sim, "wall_s": wall, "peak_rss_mib": peak_kib / 1024}))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return child()

    print("Fig. 9 run (19 POBs, forklift map), headless, dt = 0.01 s")
    all_ok = True
    medians: dict[str, float] = {}
    for label, seed in (("noise off", None), ("noise on (typical, seeds 1..)", 1)):
        ratios, walls = [], []
        sim = 0.0
        steps = 0
        for i in range(args.repeats):
            sim, wall, steps, ok = run_once(None if seed is None else seed + i)
            all_ok &= ok
            ratios.append(sim / wall)
            walls.append(wall)
        medians[label] = statistics.median(ratios)
        print(f"  {label:30s} simulated {sim:5.1f} s in median {statistics.median(walls) * 1000:6.1f} ms wall "
              f"({steps} steps): {statistics.median(ratios):6.0f}x real time "
              f"(min {min(ratios):.0f}x, max {max(ratios):.0f}x, {args.repeats} repeats)")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    probes = []
    for _ in range(3):
        out = subprocess.run([sys.executable, __file__, "--child"], capture_output=True, text=True, env=env, check=True)
        probes.append(json.loads(out.stdout.strip().splitlines()[-1]))
    rss = statistics.median(p["peak_rss_mib"] for p in probes)
    all_ok &= all(p["ok"] for p in probes)
    print(f"  peak RSS of a fresh world+BBL process running it: median {rss:.1f} MiB (3 processes)")
    speed = min(medians.values())
    print(f"goals: >= {SPEED_GOAL:.0f}x real time: {'met' if speed >= SPEED_GOAL else 'NOT met'}; "
          f"< {RSS_GOAL_MIB:.0f} MiB: {'met' if rss < RSS_GOAL_MIB else 'NOT met'}; "
          f"every run reached node11 with block1 placed: {'yes' if all_ok else 'NO'}")
    return 0 if all_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
