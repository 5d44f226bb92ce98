"""A fleet of forklifts in one warehouse: the Cooperative Planning Layer for several robots.

The coordinator (contract net, reservations and leases, joint plans), the
robot process of a fleet member, and the runner behind ``fleet-demo``.
The design, its message rate and its cost are in docs/fleet.md.
"""

__all__: list[str] = []
