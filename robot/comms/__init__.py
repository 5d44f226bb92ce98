"""The robot's communications module (World Interface): CLAMR over TCP.

``WorkstationLink`` asks the workstation for plans, reconnecting with
backoff; ``PeerServer`` lets other agents send the robot tasks; every
message is recorded in a ``MessageLog``.
"""

from .backoff import Backoff
from .link import LinkConfig, WorkstationLink, parse_address
from .log import MessageLog, MessageRecord
from .peer import Incoming, Peer
from .server import PeerServer

__all__ = [
    "Backoff",
    "Incoming",
    "LinkConfig",
    "MessageLog",
    "MessageRecord",
    "Peer",
    "PeerServer",
    "WorkstationLink",
    "parse_address",
]
