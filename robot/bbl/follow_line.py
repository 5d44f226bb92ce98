"""FOLLOW_LINE: follow the black track from this node to the next one and stop centred on it.

How it knows where it is, from sensors only:
* steering: the two ground sensors straddle the line (see ``steering``);
* arrival: a node marker is a black square wider than the line, so both
  sensors read black at once only there.  Entering the marker and leaving it
  each give the distance (by encoders) still to go until the axle is over the
  marker's centre: the sensors are ``GROUND_SENSOR_AHEAD_M`` ahead of the axle;
* reactive stop: the front IR and sonar ranges; the robot halts while something
  is closer than ``STOP_RANGE_M`` (or than the node it is about to stop on) and
  resumes once it is clear.

Failure conditions: the line is lost (no black under either sensor for
``LINE_LOST_M`` of travel), the track stays blocked longer than
``BLOCKED_TIMEOUT_S``, or no node is reached within ``MAX_TRAVEL_M``.
"""

from __future__ import annotations

import math

from robot.bbl.names import FOLLOW_LINE
from robot.bbl.perception import MARKER_HALF_M, MARKER_THRESHOLD, Odometry, blackness, front_range_m
from robot.bbl.pob import Pob
from robot.bbl.status import FailureReason, PobFailure, ReactiveResume, ReactiveStop, Status
from robot.bbl.steering import STEER_GAIN_RAD_S, drive, steer
from robot.world.khepera import (
    BODY_RADIUS_M,
    BOX_SIDE_M,
    GRIPPER_HOLD_AHEAD_M,
    GROUND_FOOTPRINT_HALF_M,
    GROUND_SENSOR_AHEAD_M,
)

__all__ = ["FollowLine"]

# Where the marker threshold trips relative to the marker's edge.  Arriving along a
# line (each sensor half on it), the threshold of 0.75 trips with the footprint
# half over the marker: on the edge.  Leaving, it trips on the edge if the line
# goes on and ``_EXIT_NO_LINE_M`` before it if it does not: the exit estimate
# takes the middle of the two, within about a millimetre of either.
_EXIT_NO_LINE_M = GROUND_FOOTPRINT_HALF_M * (2 * MARKER_THRESHOLD - 1)
_EXIT_OFFSET_M = _EXIT_NO_LINE_M / 2
# How far a held box sticks out beyond the body's front.
_HELD_OVERHANG_M = GRIPPER_HOLD_AHEAD_M + BOX_SIDE_M / 2 - BODY_RADIUS_M


class FollowLine(Pob):
    name = FOLLOW_LINE
    timeout_s = 60.0
    CRUISE_MPS = 0.20
    DECEL_MPS2 = 0.6
    MIN_SPEED_MPS = 0.01
    START_CLEARANCE_M = 0.05     # markers are ignored until the sensors have left the start node
    LINE_LOST_M = 0.05
    LOST_LEVEL = 0.12            # sum of both blacknesses below this: no line under the sensors
    STOP_RANGE_M = 0.05
    CLEAR_HYSTERESIS_M = 0.02
    NODE_MARGIN_M = 0.015        # an obstacle this far beyond the stopping point is no reason to stop
    BLOCKED_TIMEOUT_S = 4.0
    MAX_TRAVEL_M = 3.0

    def initialise(self) -> None:
        self.odo = Odometry(self.robot)
        self.target_m: float | None = None
        self.on_marker = False
        self.lost_from_m: float | None = None
        self.last_error = 0.0
        self.blocked_since_s: float | None = None
        self.stopping = False
        self.prev_s = 0.0
        self.prev_level = 0.0
        self.exit_m: float | None = None
        self.exit_checked = False

    def _crossing_m(self, s: float, level: float) -> float:
        """Distance at which ``min(blackness)`` crossed the marker threshold (interpolated)."""
        if level == self.prev_level:
            return s
        frac = (MARKER_THRESHOLD - self.prev_level) / (level - self.prev_level)
        return self.prev_s + min(1.0, max(0.0, frac)) * (s - self.prev_s)

    def _watch_marker(self, s: float, level: float, total: float) -> None:
        """Track entering and leaving the node marker; each sets the stopping distance."""
        on = level > MARKER_THRESHOLD
        if s > self.START_CLEARANCE_M:
            if on and not self.on_marker and self.exit_m is None:
                self.on_marker = True
                self.target_m = self._crossing_m(s, level) + MARKER_HALF_M + GROUND_SENSOR_AHEAD_M
            elif not on and self.on_marker:
                self.on_marker = False
                self.exit_m = self._crossing_m(s, level)
                self.target_m = self.exit_m - MARKER_HALF_M + _EXIT_OFFSET_M + GROUND_SENSOR_AHEAD_M
            elif self.exit_m is not None and not self.exit_checked and s > self.exit_m + 2 * GROUND_FOOTPRINT_HALF_M:
                # Now clear of the marker: is there a line beyond it?  That says which
                # edge offset applied when leaving it.
                self.exit_checked = True
                offset = 0.0 if total > 0.5 else _EXIT_NO_LINE_M
                self.target_m = self.exit_m - MARKER_HALF_M + offset + GROUND_SENSOR_AHEAD_M
        self.prev_s, self.prev_level = s, level

    def failure(self) -> PobFailure | None:
        s = self.odo.distance_m()
        if self.lost_from_m is not None and s - self.lost_from_m > self.LINE_LOST_M:
            return PobFailure(FailureReason.LINE_LOST,
                              "expected black tape under the ground sensors, found none for "
                              f"{s - self.lost_from_m:.3f} m after {self.lost_from_m:.3f} m of the track")
        blocked_since_s = self.blocked_since_s
        if blocked_since_s is not None and self.robot.time_s() - blocked_since_s > self.BLOCKED_TIMEOUT_S:
            return PobFailure(FailureReason.BLOCKED,
                              f"expected the track ahead to clear within {self.BLOCKED_TIMEOUT_S} s, "
                              f"found an obstacle closer than {self.STOP_RANGE_M} m")
        if s > self.MAX_TRAVEL_M:
            return PobFailure(FailureReason.LINE_LOST,
                              f"expected a node marker within {self.MAX_TRAVEL_M} m, found none")
        return None

    def _needed_range_m(self) -> float:
        """Free space the front sensors must see: room to drive on, measured against the stop.

        Cruising, the robot keeps ``STOP_RANGE_M`` clear in front of whatever
        leads: the body, or the carried box, which sticks out beyond it where
        the sensors cannot see (so holding one adds its overhang).

        Once the node marker has given the stopping point, only what lies
        between the body and that point (plus ``NODE_MARGIN_M``) is in the
        way: the robot stops there whatever is beyond.  Typically that is a
        box on the node's cargo place straight ahead.  The carried box needs
        no extra room then: it is lifted, so cargo on the floor passes under
        it, and the maps keep shelves, ramps and walls at least
        ``warehouse_maps.MIN_NODE_ROOM_M`` from every node, beyond its reach.
        """
        cruising = self.STOP_RANGE_M
        if self.robot.gripper().holding:
            cruising += _HELD_OVERHANG_M
        if self.target_m is None:
            return cruising
        to_stop = self.target_m - self.odo.distance_m() + self.NODE_MARGIN_M
        return min(cruising, to_stop)

    def _reactive_stop(self) -> bool:
        """True while the robot must stay halted for something close ahead."""
        rng = front_range_m(self.robot)
        needed = self._needed_range_m()
        if self.blocked_since_s is not None:
            if rng > needed + self.CLEAR_HYSTERESIS_M:
                self.blocked_since_s = None
                self.emit(ReactiveResume(self.robot.time_s(), self.name))
                return False
            return True
        if rng < needed:
            self.blocked_since_s = self.robot.time_s()
            self.emit(ReactiveStop(self.robot.time_s(), self.name, rng))
            return True
        return False

    def update(self) -> Status:
        if self.stopping:
            self.robot.stop()
            return Status.SUCCESS if self.odo.stopped() else Status.RUNNING
        if self._reactive_stop():
            self.robot.stop()
            return Status.RUNNING
        bl, br = blackness(self.robot)
        s = self.odo.distance_m()
        self._watch_marker(s, min(bl, br), bl + br)
        lost = bl + br < self.LOST_LEVEL and self.target_m is None
        if lost:
            if self.lost_from_m is None:
                self.lost_from_m = s
        else:
            self.lost_from_m = None
        speed = self.CRUISE_MPS
        if self.target_m is not None:
            remaining = self.target_m - s
            if remaining <= 0.0005:
                self.stopping = True
                self.robot.stop()
                return Status.RUNNING
            speed = min(speed, max(self.MIN_SPEED_MPS, math.sqrt(2 * self.DECEL_MPS2 * remaining)))
        if self.target_m is not None and (self.on_marker or bl + br < self.LOST_LEVEL):
            drive(self.robot, speed, 0.0)   # on the marker or past it with no line: hold the heading
        elif lost:
            drive(self.robot, speed, STEER_GAIN_RAD_S * math.copysign(0.5, self.last_error))
        else:
            self.last_error = bl - br
            steer(self.robot, speed, bl, br)
        return Status.RUNNING
