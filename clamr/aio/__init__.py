"""Thin asyncio wrappers over :class:`clamr.Connection`, one idea per module.

No protocol logic lives here; the sans-I/O :class:`~clamr.Connection` has
it all.  These modules move bytes between it and asyncio:

- :mod:`clamr.aio.stream`: :class:`ClamrStream`, one object per connection
  (either side), in the hypercorn style: read timeout, serialised writes
  with a write timeout, abort and close.
- :mod:`clamr.aio.server`: :func:`serve` and :class:`ClamrServer`, one
  handler task per accepted connection, closed as a whole.
- :mod:`clamr.aio.client`: :class:`ClamrClient`, ``await
  client.request(msg) -> reply`` with replies correlated to requests.
- :mod:`clamr.aio.memory`: a connected pair of streams in memory, for
  testing connection logic where a socket is not the subject.
"""

from __future__ import annotations

from .client import ClamrClient, open_client
from .server import ClamrServer, serve
from .stream import DEFAULT_READ_CHUNK_BYTES, ByteReader, ByteWriter, ClamrStream, Direction, Observer

__all__ = [
    "ClamrStream",
    "ClamrClient",
    "ClamrServer",
    "serve",
    "open_client",
    "ByteReader",
    "ByteWriter",
    "Direction",
    "Observer",
    "DEFAULT_READ_CHUNK_BYTES",
]
