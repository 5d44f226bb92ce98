"""The leases: a robot silent for ``lease_s`` of the others' reported time has gone.

The measure is the latest time any robot has reported, not the world's
clock: the world's stream and the robots' messages reach the coordinator
by different connections, and under load the one may run seconds ahead of
the other.  In lockstep a live robot's clock keeps up with the others',
but the robots' connections are separate too: a starved coordinator reads
one robot's whole backlog, and handles it, before the next robot's turn
comes, so a robot that spoke as early as the others can look seconds
behind them.  Silence is therefore judged only on what has been read: a
robot that looks silent is suspected, the event loop is let turn so that
every connection's reader reads what is waiting for it, and the robot
lapses only if its own reader (:class:`~robot.comms.peer.ReadRecord`)
read nothing in between and nothing of it is left in the inbox.  Nothing
of asyncio's internals or of the socket is looked at, so this runs the
same wherever asyncio does.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable

from ..comms import Peer
from .state import FleetState, RobotRecord

__all__ = ["Leases", "SETTLE_TURNS"]

#: Turns of the event loop a suspected robot's reader gets to read what is waiting before its silence counts:
#: one polls every socket, the next runs the readers it woke, the rest are margin.
SETTLE_TURNS = 4


class Leases:
    """Who is silent, judged on what has been read; ``on_lapse`` does what a lapse means for the rest."""

    def __init__(self, state: FleetState, on_lapse: Callable[[RobotRecord], Awaitable[None]]) -> None:
        self.state = state
        self.on_lapse = on_lapse
        self._handled: dict[Peer, int] = {}        # messages taken from the inbox, per connection
        self._suspects: set[str] = set()           # robots whose silence is being confirmed

    def handled(self, peer: Peer) -> None:
        """One more message of ``peer`` taken from the inbox."""
        self._handled[peer] = self._handled.get(peer, 0) + 1

    def heard(self, record: RobotRecord, time_s: float) -> None:
        """``record``'s robot reported its time: the leases' clock moves with the latest report."""
        record.last_seen_s = max(record.last_seen_s, time_s)
        self.state.heard_s = max(self.state.heard_s, record.last_seen_s)

    def check(self) -> None:
        """Suspect every live robot silent for ``lease_s`` while the others spoke (see the module's doc)."""
        if self.state.retiring:
            return
        for record in list(self.state.live()):
            if record.id not in self._suspects and self._overdue(record) and not self._unhandled(record):
                assert record.peer is not None
                self._suspects.add(record.id)
                self.state.spawn(self._confirm(record, record.peer.record.reads))

    def _overdue(self, record: RobotRecord) -> bool:
        return self.state.heard_s - record.last_seen_s > self.state.config.lease_s

    def _unhandled(self, record: RobotRecord) -> bool:
        """Whether ``record``'s robot has messages in the inbox the coordinator has not handled yet."""
        peer = record.peer
        return peer is not None and peer.messages_queued > self._handled.get(peer, 0)

    async def _confirm(self, record: RobotRecord, reads: int) -> None:
        """Lapse a suspected robot once every reader has had its turn, unless its own reader read since."""
        try:
            for _ in range(SETTLE_TURNS):
                await asyncio.sleep(0)
            peer = record.peer
            if (peer is None or record.lost_at_s is not None or self.state.retiring or peer.record.reads != reads
                    or self._unhandled(record) or not self._overdue(record)):
                return
            await self._lapse(record)
        finally:
            self._suspects.discard(record.id)

    async def _lapse(self, record: RobotRecord) -> None:
        state = self.state
        record.lost_at_s = state.heard_s
        held = sorted(state.table.holds(record.id))
        where = state.locate(record.id) or record.status.get("at") or "an unknown node"
        record.lost_note = (f"{record.id} lost at {where} (no report for "
                            f"{state.heard_s - record.last_seen_s:.1f} s)")
        record.status = {**record.status, "at": where}       # where it stopped, not where its last move began
        state.alert("lost", record.id, record.lost_note, task=record.current)
        state.say(f"{record.id}'s lease lapsed at {state.heard_s:.1f} s (last heard at {record.last_seen_s:.1f} s): "
                  f"released {' '.join(held) or 'nothing'}")
        record.stop_waiting(state.clock_s)
        await self.on_lapse(record)
