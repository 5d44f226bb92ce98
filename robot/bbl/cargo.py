"""PICKUP and PUTDOWN: approach the cargo place, grip or release, back off to the node.

A cargo place is marked on the floor by a short stub of line from the node
towards the shelf or ramp; the robot stands on the node facing it (the LPL
turns it so).  The approach follows the stub slowly:

* PICKUP stops when the gripper's optical barrier is interrupted (a box
  between the finger tips), creeps ``BEAM_TO_GRIP_M`` further so the box is
  deep in the jaws, and closes.  Reaching the end of the stub with the
  barrier clear means there is no box: the robot backs off and fails.
* PUTDOWN stops at the end of the stub (the ground sensors lose the line),
  where the held box is over its place, and opens.

Both then reverse by the distance the encoders counted on the way in.
"""

from __future__ import annotations

from robot.bbl.names import PICKUP, PUTDOWN
from robot.bbl.perception import Odometry, blackness
from robot.bbl.pob import Pob
from robot.bbl.status import FailureReason, PobFailure, Status
from robot.bbl.steering import drive, steer

__all__ = ["Pickup", "Putdown"]


class _CargoPob(Pob):
    timeout_s = 20.0
    APPROACH_MPS = 0.04
    BACK_MPS = 0.06
    MAX_APPROACH_M = 0.09
    STUB_END_LEVEL = 0.5   # sum of both blacknesses below this: past the end of the stub

    def initialise(self) -> None:
        self.odo = Odometry(self.robot)
        self.phase = "approach"
        self.approach_m = 0.0
        self.pending: PobFailure | None = None
        self.creep_from_m: float | None = None

    def _back_off(self) -> Status:
        s = self.odo.distance_m()
        if s > 0.0005:
            drive(self.robot, -min(self.BACK_MPS, max(0.01, 2.0 * s)), 0.0)
            return Status.RUNNING
        self.robot.stop()
        if not self.odo.stopped():
            return Status.RUNNING
        if self.pending is not None:
            return self.fail(self.pending.reason, self.pending.detail)
        return Status.SUCCESS

    def _stop_then(self, phase: str) -> None:
        self.robot.stop()
        self.approach_m = self.odo.distance_m()
        self.phase = phase

    def _wait_stopped(self) -> bool:
        self.robot.stop()
        return self.odo.stopped()

    def _follow_stub(self) -> tuple[float, float]:
        bl, br = blackness(self.robot)
        steer(self.robot, self.APPROACH_MPS, bl, br)
        return bl, br


class Pickup(_CargoPob):
    name = PICKUP
    BEAM_TO_GRIP_M = 0.02

    def activation(self) -> PobFailure | None:
        g = self.robot.gripper()
        if g.holding:
            return PobFailure(FailureReason.NOT_APPLICABLE, "expected an empty gripper, found it holding a box")
        return None

    def initialise(self) -> None:
        super().initialise()
        self.robot.gripper_open()

    def update(self) -> Status:
        g = self.robot.gripper()
        if self.phase == "approach":
            if g.fingers != "open":
                self.robot.stop()
                return Status.RUNNING
            s = self.odo.distance_m()
            if g.object_sensed:
                if self.creep_from_m is None:
                    self.creep_from_m = s
                if s - self.creep_from_m >= self.BEAM_TO_GRIP_M:
                    self._stop_then("settle")
                    return Status.RUNNING
            bl, br = self._follow_stub()
            if self.creep_from_m is None and (bl + br < self.STUB_END_LEVEL or s > self.MAX_APPROACH_M):
                self.pending = PobFailure(FailureReason.NO_BOX_IN_REACH,
                                          f"expected a box between the gripper fingers by the end of the place mark, "
                                          f"found the barrier clear after {s:.3f} m")
                self._stop_then("back")
            return Status.RUNNING
        if self.phase == "settle":
            if self._wait_stopped():
                self.robot.gripper_close()
                self.phase = "grip"
            return Status.RUNNING
        if self.phase == "grip":
            self.robot.stop()
            if g.fingers != "closed":
                return Status.RUNNING
            if not g.holding:
                self.robot.gripper_open()
                self.pending = PobFailure(FailureReason.NO_BOX_IN_REACH,
                                          "expected a box held after closing the gripper, found the barrier clear")
            self.phase = "back"
            return Status.RUNNING
        return self._back_off()


class Putdown(_CargoPob):
    name = PUTDOWN

    def activation(self) -> PobFailure | None:
        g = self.robot.gripper()
        if not g.holding:
            return PobFailure(FailureReason.NOT_APPLICABLE,
                              f"expected the gripper holding a box, found fingers {g.fingers} and barrier "
                              f"{'interrupted' if g.object_sensed else 'clear'}")
        return None

    def update(self) -> Status:
        g = self.robot.gripper()
        if self.phase == "approach":
            s = self.odo.distance_m()
            bl, br = self._follow_stub()
            if bl + br < self.STUB_END_LEVEL:
                self._stop_then("settle")
            elif s > self.MAX_APPROACH_M:
                self.pending = PobFailure(FailureReason.PLACE_NOT_FOUND,
                                          f"expected the place mark to end within {self.MAX_APPROACH_M} m, found it "
                                          f"continuing after {s:.3f} m")
                self._stop_then("back")
            return Status.RUNNING
        if self.phase == "settle":
            if self._wait_stopped():
                self.robot.gripper_open()
                self.phase = "release"
            return Status.RUNNING
        if self.phase == "release":
            self.robot.stop()
            if g.fingers == "open":
                self.phase = "back"
            return Status.RUNNING
        return self._back_off()
