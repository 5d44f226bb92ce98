"""Robot-side cost of asking for plans (the drawback the paper names).

"The robot's own cost": formulating the REQUEST PLAN, decoding the INFORM
PLAN, translating the plan into POBs (and storing it).  Measured as CPU time
of this process, the robot, per plan request, with the reply line recorded
from a real workstation at the start of the run (so the decoding work is
the real one).  Cases: the forklift task (4 steps) and a long plan (many
tasks on the larger map), each with a library miss (request + decode +
store + translate) and a library hit (lookup + validation + translate).
Then end to end, wall clock from task to first POB with a real workstation
process, and the round trip to a fork-per-request SHOP2 under SBCL (the
peer; skipped with a note when sbcl is absent) for the hit ratio.

    python benchmarks/robot_overhead.py [--repeats 7] [--loops 200] [--e2e 5]

Goals (issue 7): robot-side cost < 1 ms for the forklift task; a library
hit at least 100x cheaper than a round trip to fork-per-request SHOP2.
"""

from __future__ import annotations

import argparse
import asyncio
import shutil
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import warehouse_maps as wm  # noqa: E402
from clamr import decode, encode  # noqa: E402
from robot.agent import AgentConfig, RobotAgent  # noqa: E402
from robot.caps import format_mib, peak_rss_bytes  # noqa: E402
from robot.comms import WorkstationLink  # noqa: E402
from robot.lpl.library import PlanLibrary  # noqa: E402
from robot.lpl.onboard import ShopValidator  # noqa: E402
from robot.lpl.provider import WorkstationPlanner, steps_of_reply  # noqa: E402
from robot.lpl.request import PlanRequest, build_request  # noqa: E402
from robot.lpl.terms import Atom  # noqa: E402
from robot.lpl.translate import Translator  # noqa: E402
from robot.lpl.world_model import WorldModel  # noqa: E402
from workstation import WorkstationConfig, running_workstation, start_workstation_process  # noqa: E402

FORKLIFT_TASK: list[Atom] = [("UNLOAD", "ROBOT1", "BLOCK1", "NODE11")]
# The long plan: block1 carried round the larger warehouse's shelves, 20 tasks.
LONG_TARGETS = ["N02", "N22", "N42", "N62", "N04", "N24", "N44", "N64", "N05", "N25"] * 2


def long_tasks() -> list[Atom]:
    out: list[Atom] = []
    previous = "N06"
    for target in LONG_TARGETS:
        if target == previous:
            continue
        out.append(("UNLOAD", "ROBOT1", "BLOCK1", target))
        previous = target
    return out


def median_us(fn: Callable[[], None], repeats: int, loops: int) -> float:
    """Median over ``repeats`` of the mean CPU time of ``loops`` calls, in microseconds."""
    samples = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(loops):
            fn()
        samples.append((time.process_time() - t0) / loops * 1e6)
    return statistics.median(samples)


async def record_reply(address: str, request: PlanRequest) -> bytes:
    link = WorkstationLink(address, "robot1")
    message = request.to_message(id="r1-bench", sender="robot1", receiver="workstation")
    reply = await link.request(message, timeout_s=120)
    await link.close()
    return encode(reply)


def robot_side(map_name: str, tasks: list[Atom], reply_line: bytes, repeats: int, loops: int) -> dict[str, float]:
    warehouse = wm.load_map(map_name)
    world = WorldModel.from_map(warehouse, "robot1")
    translator = Translator(warehouse, "robot1")
    request = build_request(world, tasks)
    steps = steps_of_reply(decode(reply_line), request)  # type: ignore[arg-type]
    counter = iter(range(10**9))

    def miss() -> None:
        req = build_request(world, tasks)
        encode(req.to_message(id=f"r1-{next(counter)}", sender="robot1", receiver="workstation"))
        got = steps_of_reply(decode(reply_line), req)  # type: ignore[arg-type]
        PlanLibrary().store("FORKLIFT", req.tasks, req.state, got)
        translator.translate_plan(got, world.pose, world.cargo)

    library = PlanLibrary(validator=ShopValidator())
    library.store("FORKLIFT", request.tasks, request.state, steps)
    bare = PlanLibrary()
    bare.store("FORKLIFT", request.tasks, request.state, steps)

    def hit() -> None:
        req = build_request(world, tasks)
        entry = library.lookup("FORKLIFT", req.tasks, req.state)
        assert entry is not None
        translator.translate_plan(entry.steps, world.pose, world.cargo)

    def hit_unvalidated() -> None:
        req = build_request(world, tasks)
        entry = bare.lookup("FORKLIFT", req.tasks, req.state)
        assert entry is not None
        translator.translate_plan(entry.steps, world.pose, world.cargo)

    def formulate() -> None:
        encode(build_request(world, tasks).to_message(id="r1-1", sender="robot1", receiver="workstation"))

    def decode_reply() -> None:
        steps_of_reply(decode(reply_line), request)  # type: ignore[arg-type]

    def translate() -> None:
        translator.translate_plan(steps, world.pose, world.cargo)

    hit()  # warm the validator's domain cache
    return {
        "steps": float(len(steps)),
        "pobs": float(sum(len(s.pobs) for s in translator.translate_plan(steps, world.pose, world.cargo))),
        "formulate_us": median_us(formulate, repeats, loops),
        "decode_us": median_us(decode_reply, repeats, loops),
        "translate_us": median_us(translate, repeats, loops),
        "miss_us": median_us(miss, repeats, loops),
        "hit_us": median_us(hit, repeats, max(1, loops // 4)),
        "hit_unvalidated_us": median_us(hit_unvalidated, repeats, loops),
    }


async def first_pob_s(address: str, library_path: Path | None) -> float:
    agent = RobotAgent(AgentConfig(workstation=address, library_path=library_path))
    await agent.start()
    try:
        report = (await agent.run_job(FORKLIFT_TASK)).report
    finally:
        await agent.close()
    assert report.ok and report.first_pob_wall_s is not None, report.failure
    return report.first_pob_wall_s


async def round_trip_s(address: str, request: PlanRequest, repeats: int) -> float:
    link = WorkstationLink(address, "robot1")
    planner = WorkstationPlanner(link)
    await planner.plan(request)  # connect, warm
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        await planner.plan(request)
        samples.append(time.perf_counter() - t0)
    await link.close()
    return statistics.median(samples)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--loops", type=int, default=200)
    ap.add_argument("--e2e", type=int, default=5, help="end-to-end repeats (fresh robot each time)")
    args = ap.parse_args(argv)
    print(f"robot_overhead: repeats={args.repeats} loops={args.loops} e2e={args.e2e}")
    forklift_req = build_request(WorldModel.from_map(wm.load_map("forklift"), "robot1"), FORKLIFT_TASK)
    long_req = build_request(WorldModel.from_map(wm.load_map("warehouse"), "robot1"), long_tasks())

    async def recorded() -> tuple[bytes, bytes]:
        async with running_workstation(WorkstationConfig(planner="embedded")) as ws:
            return await record_reply(ws.address, forklift_req), await record_reply(ws.address, long_req)

    forklift_line, long_line = asyncio.run(recorded())
    rows = [("forklift", robot_side("forklift", FORKLIFT_TASK, forklift_line, args.repeats, args.loops)),
            ("long plan", robot_side("warehouse", long_tasks(), long_line, args.repeats, max(1, args.loops // 10)))]
    print("\nrobot-side CPU per plan request (median of repeats, microseconds)")
    print(f"{'case':<10} {'steps':>5} {'POBs':>5} {'formulate':>10} {'decode':>8} {'translate':>10} "
          f"{'MISS total':>11} {'HIT':>8} {'HIT novalid':>12}")
    for name, r in rows:
        print(f"{name:<10} {r['steps']:>5.0f} {r['pobs']:>5.0f} {r['formulate_us']:>10.1f} {r['decode_us']:>8.1f} "
              f"{r['translate_us']:>10.1f} {r['miss_us']:>11.1f} {r['hit_us']:>8.1f} {r['hit_unvalidated_us']:>12.1f}")
    fk = rows[0][1]
    print(f"goal robot-side < 1 ms for the forklift task: miss {fk['miss_us'] / 1000:.3f} ms, "
          f"hit {fk['hit_us'] / 1000:.3f} ms -> {'met' if fk['miss_us'] < 1000 else 'NOT met'}")

    print("\nend to end, task to first POB (wall, median; fresh robot each run)")
    with start_workstation_process(["--planner", "embedded"]) as proc:
        miss = statistics.median(asyncio.run(first_pob_s(proc.address, None)) for _ in range(args.e2e))
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            lib = Path(tmp) / "lib.json"
            asyncio.run(first_pob_s(proc.address, lib))
            hit = statistics.median(asyncio.run(first_pob_s(proc.address, lib)) for _ in range(args.e2e))
        embedded_rt = asyncio.run(round_trip_s(proc.address, forklift_req, args.e2e * 2))
    print(f"library miss (embedded planner in a workstation process): {miss * 1000:8.2f} ms")
    print(f"library hit  (no message sent):                           {hit * 1000:8.2f} ms")
    print(f"round trip to the embedded workstation planner:           {embedded_rt * 1000:8.2f} ms")

    print("\nlibrary hit vs a round trip to fork-per-request SHOP2 (SBCL)")
    if shutil.which("sbcl") is None:
        print("sbcl not installed: peer not measured")
    else:
        try:
            with start_workstation_process(["--planner", "sbcl"]) as proc:
                sbcl_rt = asyncio.run(round_trip_s(proc.address, forklift_req, args.e2e))
        except Exception as exc:  # the peer could not start: say so, keep our figures
            print(f"could not start the sbcl workstation: {exc}")
        else:
            ratio = sbcl_rt / (fk["hit_us"] / 1e6)
            print(f"round trip, fork-per-request SHOP2: {sbcl_rt * 1000:.1f} ms; library hit: "
                  f"{fk['hit_us'] / 1000:.3f} ms; hit is {ratio:,.0f}x cheaper "
                  f"(goal >= 100x: {'met' if ratio >= 100 else 'NOT met'})")
    print(f"\npeak RSS of this benchmark process: {format_mib(peak_rss_bytes())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
