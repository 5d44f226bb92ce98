"""How much memory the robot process really needs: the figure its "cap too small" message quotes.

For each job, against a real workstation process: what the robot's loaded
code maps before the cap is set (read from the robot's own refusal of a
16 MiB cap), its peak address space and peak RSS with no cap (from its
summary), and the caps in ``--step`` MiB steps from the loaded code up to
3 MiB above it under which the job fails.  Failure is not monotonic in the
cap (glibc's malloc takes other paths when an arena cannot be reserved, so a
job may pass under one cap and fail under a slightly larger one), so every
step is tried rather than bisected; ``need`` is one step above the largest
cap that failed.  The address space is what RLIMIT_AS bounds; ``growth``
(need minus loaded code) is what ``robot.caps.JOB_GROWTH_BYTES`` must cover.

    python benchmarks/robot_memory.py [--repeats 1] [--step 0.25]
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robot.caps import JOB_GROWTH_BYTES  # noqa: E402
from workstation import start_workstation_process  # noqa: E402

JOBS = {
    "forklift (paper)": ["--map", "forklift", "--task", "(unload robot1 block1 node11)"],
    "warehouse, 4 jobs": ["--map", "warehouse", "--task", "(unload robot1 block1 n22)",
                          "--task", "(unload robot1 block1 n42)", "--task", "(unload robot1 block1 n62)",
                          "--task", "(unload robot1 block1 n04)"],
}
_MIB = 1 << 20


def run_robot(address: str, job: list[str], cap: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "robot", "--workstation", address, "--view", "quiet",
                           "--mem-limit", cap, *job], capture_output=True, text=True, timeout=600, check=False)


def mib_after(pattern: str, text: str) -> float:
    match = re.search(pattern + r" ([\d.]+) MiB", text)
    if match is None:
        raise SystemExit(f"expected {pattern!r} followed by a size in MiB, found:\n{text[-2000:]}")
    return float(match.group(1))


def largest_failing_cap(address: str, job: list[str], low: float, high: float, step: float) -> float | None:
    """The largest cap in ``low, low + step, ... < high`` under which the job fails (None: none fails)."""
    failed = None
    cap = low
    while cap < high:
        if run_robot(address, job, f"{cap:.3f}M").returncode != 0:
            failed = cap
        cap += step
    return failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=1, help="runs per figure; the median is printed (default 1)")
    parser.add_argument("--step", type=float, default=0.25, help="cap step, MiB (default 0.25)")
    args = parser.parse_args(argv)
    print(f"robot memory: median of {args.repeats} runs; caps tried in {args.step} MiB steps; "
          f"robot.caps.JOB_GROWTH_BYTES = {JOB_GROWTH_BYTES / _MIB:.2f} MiB")
    print(f"{'job':<20} {'code MiB':>9} {'peak AS':>8} {'peak RSS':>9} {'need':>6} {'growth':>7}")
    worst = 0.0
    with start_workstation_process(["--planner", "embedded", "--quiet"]) as ws:
        for name, job in JOBS.items():
            loaded, peak_as, peak_rss, needs = [], [], [], []
            for _ in range(args.repeats):
                refused = run_robot(ws.address, job, "16M")
                loaded.append(mib_after("code alone maps", refused.stderr))
                free = run_robot(ws.address, job, "none")
                if free.returncode != 0:
                    raise SystemExit(f"{name}: expected the job to complete without a cap, found:\n{free.stderr}")
                peak_as.append(mib_after("peak address space", free.stdout))
                peak_rss.append(mib_after("peak RSS:", free.stdout))
                failed = largest_failing_cap(ws.address, job, loaded[-1], loaded[-1] + 3.0, args.step)
                needs.append(loaded[-1] if failed is None else failed + args.step)
            code, need = statistics.median(loaded), max(needs)
            worst = max(worst, need - code)
            print(f"{name:<20} {code:>9.2f} {statistics.median(peak_as):>8.2f} {statistics.median(peak_rss):>9.2f} "
                  f"{need:>6.2f} {need - code:>7.2f}")
    ok = worst * _MIB <= JOB_GROWTH_BYTES
    print(f"largest growth {worst:.2f} MiB: {'within' if ok else 'ABOVE'} the margin the robot quotes")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
