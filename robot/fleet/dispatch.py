"""The contract net, as the coordinator runs it: tasks, rounds of announcements, offers, awards.

A pure object (no I/O, no clocks of its own: the caller says what time it
is in simulated seconds), so every rule can be walked in a test.

* A task is a box to take from a ramp place to a shelf place.  New tasks,
  and tasks whose robot failed them or disappeared, are *pending*.
* A round announces every pending task to every idle robot at once.  It
  closes when each of them has made its offers or at its deadline.
* Tasks are then awarded lowest offer first: the cheapest (task, robot)
  pair of the round wins, then the cheapest pair of what is left, and so
  on, one task per robot; a tie goes to the earlier task, then to the robot
  whose name sorts first.  A task nobody could take is pending again.
  An offer counts ``AGING_M_PER_S`` metres less for every simulated second
  its task has waited (at the round's opening), so a task far from every
  robot is not passed over for ever: a box left on the ramp also holds
  back the truck's next box for that place.
* A task given to a robot directly (a scenario's, an operator's) is never
  announced; when it fails it is ``failed``, not pending again.
* A robot does one task at a time: it is idle again when it reports the
  task done, failed or cancelled.  An operator's task for a robot that is
  busy is *queued* for it (:meth:`Dispatcher.queue`): never announced, it
  waits its turn at the coordinator, and is cancelled there if withdrawn
  before it began.  A task a peer cancelled (``REQUEST
  :action CANCEL`` at its robot) is not announced again.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from ..errors import FleetError
from ..lpl.terms import Atom

__all__ = ["Task", "Round", "Award", "Dispatcher", "DEFAULT_BID_WINDOW_S", "AGING_M_PER_S"]

#: How long (simulated) a round waits for offers before it awards what it has.
DEFAULT_BID_WINDOW_S = 2.0
#: How much cheaper an offer counts per simulated second its task has waited (metres per second):
#: enough that a task 10 m out of everyone's way wins within about five minutes, too little to
#: send robots across the warehouse for tasks that are merely a little older.
AGING_M_PER_S = 0.03


@dataclass
class Task:
    """Deliver ``box`` from ramp place ``source`` to shelf place ``target``."""

    id: str
    number: int
    box: str
    source: str
    target: str
    #: held (box not there yet), pending, announced, awarded, queued (an operator's, waiting for its busy robot),
    #: done, failed, abandoned, cancelled
    state: str = "pending"
    robot: str | None = None
    announcements: int = 0          # how many rounds announced it
    taken_back: int = 0             # how often a robot failed it or disappeared with it (then re-announced)
    refused_by: set[str] = field(default_factory=set)   # robots that failed it: not offered it again
    created_s: float = 0.0          # when it became a task (simulated)
    #: Given to its robot directly (a scenario's or an operator's tasks), not won: it never goes back to the net.
    given: tuple[Atom, ...] = ()


@dataclass
class Round:
    """One announcement of the pending tasks to the idle robots."""

    number: int
    tasks: tuple[str, ...]
    invited: frozenset[str]
    deadline_s: float
    opened_s: float = 0.0
    offers: dict[str, dict[str, float]] = field(default_factory=dict)   # task id -> robot -> cost
    answered: set[str] = field(default_factory=set)


@dataclass(frozen=True)
class Award:
    """A task given to a robot, with every offer the round received for it."""

    task: Task
    winner: str
    cost: float
    offers: dict[str, float]


class Dispatcher:
    """The manager's side of the contract net for a fleet of ``robots``."""

    def __init__(self, robots: Iterable[str], bid_window_s: float = DEFAULT_BID_WINDOW_S) -> None:
        self.robots = set(robots)
        self.idle = set(self.robots)
        self.bid_window_s = bid_window_s
        self.tasks: dict[str, Task] = {}
        self.round: Round | None = None
        self._rounds = 0

    def add(self, box: str, source: str, target: str, now_s: float = 0.0, given: Sequence[Atom] = ()) -> Task:
        """A new pending task (``now_s``: when, in simulated seconds; ``given``: the tasks of one given directly)."""
        number = len(self.tasks) + 1
        task = Task(f"t{number}", number, box, source, target, created_s=now_s, given=tuple(given))
        self.tasks[task.id] = task
        return task

    def pending(self) -> list[Task]:
        return sorted((t for t in self.tasks.values() if t.state == "pending"), key=lambda t: t.number)

    def open_round(self, now_s: float) -> Round | None:
        """Announce every pending task to every idle robot, unless a round is open or either is missing."""
        if self.round is not None:
            return None
        tasks = self.pending()
        if not tasks or not self.idle:
            return None
        self._rounds += 1
        for task in tasks:
            task.state = "announced"
            task.announcements += 1
        self.round = Round(self._rounds, tuple(t.id for t in tasks), frozenset(self.idle), now_s + self.bid_window_s,
                           opened_s=now_s)
        return self.round

    def offer(self, robot: str, task_id: str, cost: float) -> None:
        """``robot`` offers to do ``task_id`` for ``cost``; offers outside the open round are ignored."""
        current = self.round
        if current is None or robot not in current.invited or task_id not in current.tasks:
            return
        if not cost >= 0:
            raise FleetError(f"expected a cost of zero or more from {robot}, found {cost!r}")
        if robot in self.tasks[task_id].refused_by:
            return
        current.offers.setdefault(task_id, {})[robot] = cost

    def answered(self, robot: str) -> None:
        """``robot`` has made all the offers it will make in the open round."""
        if self.round is not None and robot in self.round.invited:
            self.round.answered.add(robot)

    def close_round(self, now_s: float) -> list[Award] | None:
        """The awards, when the open round is complete or past its deadline; None while it is still open."""
        current = self.round
        if current is None:
            return None
        invited = current.invited & self.idle
        if not invited <= current.answered and now_s < current.deadline_s:
            return None
        self.round = None
        candidates = sorted(
            (round(cost - AGING_M_PER_S * max(0.0, current.opened_s - self.tasks[task_id].created_s), 6),
             self.tasks[task_id].number, robot, task_id)
            for task_id in current.tasks
            if self.tasks[task_id].state == "announced"
            for robot, cost in current.offers.get(task_id, {}).items()
            if robot in self.idle
        )
        awards: list[Award] = []
        for _rank, _number, robot, task_id in candidates:
            task = self.tasks[task_id]
            if task.state != "announced" or robot not in self.idle:
                continue
            task.state, task.robot = "awarded", robot
            self.idle.discard(robot)
            offers = dict(current.offers.get(task_id, {}))
            awards.append(Award(task, robot, offers[robot], offers))
        for task_id in current.tasks:
            if self.tasks[task_id].state == "announced":
                self.tasks[task_id].state = "pending"
        return sorted(awards, key=lambda a: a.task.number)

    def assign(self, task_id: str, robot: str) -> Task:
        """Give ``task_id`` to ``robot`` without a round (joint planning decided it)."""
        task = self.tasks[task_id]
        task.state, task.robot = "awarded", robot
        self.idle.discard(robot)
        return task

    def queue(self, task_id: str, robot: str) -> Task:
        """Keep a given task for ``robot``, busy now, until it is free: no round, no award, the robot stays busy."""
        task = self.tasks[task_id]
        if not task.given:
            raise FleetError(f"expected a task given to a robot directly to queue, found {task_id}, the contract net's")
        task.state, task.robot = "queued", robot
        return task

    def withdraw(self, task_id: str) -> None:
        """A queued task withdrawn before it began: cancelled, and its robot (busy with another) left as it is."""
        task = self.tasks[task_id]
        if task.state != "queued":
            raise FleetError(f"expected {task_id} queued, found it {task.state}")
        task.state = "cancelled"

    def done(self, task_id: str) -> None:
        task = self.tasks[task_id]
        task.state = "done"
        if task.robot in self.robots:
            self.idle.add(task.robot)

    def failed(self, task_id: str) -> None:
        """The task's robot gave it up: it goes back to the contract net, never to that robot again.

        When every robot of the fleet has failed it, it is ``abandoned``.
        """
        task = self.tasks[task_id]
        if task.state == "done":
            return
        if task.given:
            if task.robot in self.robots:
                self.idle.add(task.robot)
            task.state = "failed"
            return
        if task.robot is not None:
            task.refused_by.add(task.robot)
        if task.robot in self.robots:
            self.idle.add(task.robot)
        task.state, task.robot = "pending", None
        task.taken_back += 1
        if self.robots <= task.refused_by:
            task.state = "abandoned"

    def cancelled(self, task_id: str) -> None:
        """A peer cancelled the task at its robot: the robot is idle again, the task is not announced again."""
        task = self.tasks[task_id]
        if task.state == "done":
            return
        if task.robot in self.robots:
            self.idle.add(task.robot)
        task.state = "cancelled"

    def lost(self, robot: str) -> list[Task]:
        """``robot`` has gone: its unfinished tasks of the contract net are pending again (to be re-announced).

        A task given to it directly (running or queued) is ``failed``: it was for that robot, and never
        goes to the net (the coordinator tells the operator).
        """
        self.robots.discard(robot)
        self.idle.discard(robot)
        if self.round is not None and robot in self.round.invited:
            self.round.invited = self.round.invited - {robot}
        unfinished = [t for t in self.tasks.values()
                      if t.robot == robot and t.state not in ("done", "cancelled", "failed")]
        back = []
        for task in unfinished:
            if task.given:
                task.state = "failed"
                continue
            task.state, task.robot = "pending", None
            task.taken_back += 1
            back.append(task)
        return back

    def hold(self, task_id: str) -> None:
        """Keep a pending task out of the rounds until :meth:`ready` (its box is on its way back)."""
        task = self.tasks[task_id]
        if task.state == "pending":
            task.state = "held"

    def ready(self, task_id: str) -> None:
        task = self.tasks[task_id]
        if task.state == "held":
            task.state = "pending"

    def all_done(self) -> bool:
        return bool(self.tasks) and all(t.state == "done" for t in self.tasks.values())
