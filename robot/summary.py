"""The summary the robot prints at the end of every job.

It lists the plan steps (as SHOP2 prints them, Fig. 8), the POBs that were
executed, one per line and in order (Fig. 9), the final pose and where the
job's boxes ended up.  Pose and boxes come from the simulator's ground
truth: that is what a person watching the warehouse would see.
"""

from __future__ import annotations

from collections.abc import Sequence

from warehouse_maps import WarehouseMap

from .lpl.job import JobReport
from .lpl.layer import SOURCE_NAMES
from .lpl.terms import format_atom
from .world import World

__all__ = ["format_summary", "POBS_HEADER"]

POBS_HEADER = "POBs executed"


def _boxes_of(report: JobReport, world: World) -> list[str]:
    known = {b.lower() for b in world.box_positions()}
    named = [arg.lower() for task in report.tasks for arg in task[1:] if arg.lower() in known]
    return sorted(dict.fromkeys(named)) or sorted(known)


def box_whereabouts(world: World, warehouse: WarehouseMap, box_id: str) -> str:
    """``"on the place at node11 (shelf1), x ... y ..."``, ``"held by the robot"`` or coordinates."""
    if world.held_box() == box_id:
        return "held by the robot"
    node = world.box_place(box_id)
    x, y = world.box_positions()[box_id]
    if node is not None:
        place = warehouse.place_at(node)
        obstacle = f" ({place.obstacle})" if place is not None else ""
        return f"on the place at {node}{obstacle}, x {_num(x)} m, y {_num(y)} m"
    return f"not on any cargo place, x {_num(x)} m, y {_num(y)} m"


def _num(value: float) -> str:
    """Three decimals, and never "-0.000"."""
    text = f"{value:.3f}"
    return "0.000" if text == "-0.000" else text


def format_summary(
    report: JobReport,
    world: World,
    warehouse: WarehouseMap,
    job_number: int = 1,
    extra: Sequence[str] = (),
) -> str:
    """The end-of-job summary as text (no trailing newline)."""
    lines: list[str] = []
    tasks = " ".join(format_atom(t) for t in report.tasks)
    state = "done" if report.ok else ("CANCELLED" if report.cancelled else "FAILED")
    lines.append(f"=== job {job_number} {state}: {tasks} ===")
    for n, plan in enumerate(report.plans, 1):
        why = "" if plan.reason == "task" else f", re-plan after: {plan.reason}"
        label = "plan" if len(report.plans) == 1 else f"plan {n}"
        lines.append(f"{label}: {len(plan.steps)} steps from the {SOURCE_NAMES.get(plan.source, plan.source)}{why}")
        lines += [format_atom(step) for step in plan.steps]
    if not report.plans:
        lines.append("plan: none")
    lines.append(f"{POBS_HEADER}: {len(report.pobs)}")
    lines += list(report.pobs)
    pose = world.pose()
    node, off = world.nearest_node()
    lines.append(
        f"final pose: {node} facing {pose.compass} (x {_num(pose.x_m)} m, y {_num(pose.y_m)} m, "
        f"heading {pose.heading_deg:.1f} deg, {off * 1000:.1f} mm from the node)"
    )
    for box in _boxes_of(report, world):
        lines.append(f"{box}: {box_whereabouts(world, warehouse, box)}")
    if report.replans:
        lines.append(f"re-plans: {report.replans}")
    if report.failure:
        lines.append(f"{'cancelled' if report.cancelled else 'failure'}: {report.failure}")
    first = f"; first POB after {report.first_pob_wall_s:.3f} s" if report.first_pob_wall_s is not None else ""
    lines.append(f"time: {report.sim_time_s:.1f} s simulated, {report.wall_time_s:.3f} s wall{first}")
    lines += list(extra)
    return "\n".join(lines)
