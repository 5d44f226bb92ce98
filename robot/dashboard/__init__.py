"""The operator's web console: the warehouse as SVG, the robots' plans and queues, live (docs/fleet.md).

Served beside the capped robots, never inside them: by fleet-demo's own
process for a fleet (:mod:`robot.dashboard.fleet`), by a child process of
``python -m robot`` for one robot (:mod:`robot.dashboard.robot`).
"""
