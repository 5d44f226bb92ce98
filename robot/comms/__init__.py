"""The robot's communications module (World Interface): CLAMR over TCP.

``WorkstationLink`` asks the workstation (or the first of a list that
answers) for plans, reconnecting with backoff and asking again with the same
id when a link is lost; ``PeerServer`` lets other agents send the robot tasks; every
message is recorded in a ``MessageLog``.
"""

from .backoff import Backoff
from .link import LinkConfig, WorkstationLink, parse_address, parse_addresses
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
    "parse_addresses",
]
