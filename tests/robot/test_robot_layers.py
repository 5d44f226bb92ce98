"""One assembly of the layers for both agents (robot.layers): the options reach the layers they concern.

Real layers over a real pymunk world; the fleet's options (no cargo from
the map, tracks to avoid, its own yield rate, a hook before each plan)
are checked on the built layers, and the single robot's defaults beside
them, so a builder that dropped an option fails here.
"""

from __future__ import annotations

import warehouse_maps as wm
from robot.cpl.fleet_layout import FleetLayout
from robot.layers import LayerOptions, build_layers
from robot.lpl.job_runner import TICKS_PER_YIELD
from robot.lpl.layer import PlanOutcome
from robot.lpl.library import PlanLibrary
from robot.world import World


def test_the_single_robots_layers_share_one_interface_and_the_maps_cargo() -> None:
    warehouse = wm.load_map("forklift")
    world = World(warehouse, robot_id="robot1")
    layers = build_layers(warehouse, world.interface, PlanLibrary(None, 8, None), None, None,
                          LayerOptions("robot1"))
    assert layers.bbl.robot is world.interface and layers.cpl.sensors is world.interface
    assert layers.runner.lpl is layers.lpl and layers.runner.bbl is layers.bbl
    assert layers.cpl.world is layers.lpl.world
    assert layers.lpl.world.cargo == {box.id.upper(): box.place for box in warehouse.cargo} != {}
    assert layers.runner.ticks_per_yield == TICKS_PER_YIELD and layers.runner.before_plan is None
    assert layers.lpl.translator.blocked == set()
    before = layers.runner.world_version
    layers.cpl.on_world_change()                  # a peer changed the beliefs: the runner hears of it
    assert layers.runner.world_version == before + 1


def test_a_fleet_members_options_reach_its_layers() -> None:
    warehouse = wm.load_map("warehouse")
    layout = FleetLayout.of(warehouse, 2)
    world = World(warehouse, robot_id="robot1")

    async def secure(plan: PlanOutcome) -> None:
        """The fleet member's hook: reserve the plan's route (here: nothing to reserve)."""

    avoid = layout.avoid("robot1")
    options = LayerOptions("robot1", "fleet", ticks_per_yield=5, cargo_from_map=False, avoid=avoid,
                           before_plan=secure)
    layers = build_layers(warehouse, world.interface, PlanLibrary(None, 8, None), None, None, options)
    assert avoid and layers.lpl.translator.blocked == set(avoid)
    assert layers.lpl.world.cargo == {}
    assert layers.runner.ticks_per_yield == 5
    assert layers.runner.before_plan is secure
    assert layers.lpl.domain.lower() == layers.cpl.domain.lower() == "fleet"
