"""``python -m robot.fleet``: run a fleet (the runner behind ``fleet-demo``, with every option)."""

from .demo import main_full

raise SystemExit(main_full())
