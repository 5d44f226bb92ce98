"""The INTERRAP Behaviour-Based Layer: Patterns of Behaviour (POBs) and their queue runner.

POBs see only a :class:`robot.world.RobotInterface` (sensors and actuators).
"""

from robot.bbl.cargo import Pickup, Putdown
from robot.bbl.follow_line import FollowLine
from robot.bbl.layer import BehaviourLayer, QueueResult
from robot.bbl.pob import Pob
from robot.bbl.registry import POB_NAMES, POBS, canonical_name
from robot.bbl.status import (
    Event,
    FailureReason,
    PobFailed,
    PobFailure,
    PobStarted,
    PobSucceeded,
    QueueFinished,
    QueueStarted,
    ReactiveResume,
    ReactiveStop,
    Status,
)
from robot.bbl.turn import TurnLeft, TurnRight

__all__ = [
    "BehaviourLayer",
    "QueueResult",
    "Pob",
    "Status",
    "FailureReason",
    "PobFailure",
    "Event",
    "QueueStarted",
    "PobStarted",
    "PobSucceeded",
    "PobFailed",
    "ReactiveStop",
    "ReactiveResume",
    "QueueFinished",
    "POBS",
    "POB_NAMES",
    "canonical_name",
    "FollowLine",
    "TurnLeft",
    "TurnRight",
    "Pickup",
    "Putdown",
]
