"""``python -m clamr``: send a message, watch a stream, listen on a port.

    python -m clamr send HOST:PORT '(REQUEST :id r1-7 :action PLAN :params (...))'
    python -m clamr watch capture.log        # or: ... | python -m clamr watch
    python -m clamr listen --port 7777 --ack

Exit codes: 0 success; 1 the peer answered with a failure (``send``) or the
stream held violations (``watch``); 2 bad usage, a bad message or a port
``listen`` cannot listen on; 3 the
connection failed, timed out or the peer broke the protocol; 130 after Ctrl-C and
143 after SIGTERM (one line, ``clamr: interrupted``).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from collections.abc import Sequence as Seq
from typing import BinaryIO, TextIO

from .aio import ClamrClient, ClamrStream, serve
from .aio.auth import authenticate
from .aio.tls import answered_in_plain_text, client_context, speaks_tls, tls_failure
from .cannot_listen import cannot_listen, port_problem
from .closed_stdout import quiet_on_closed_stdout, stdout_reader_gone
from .codec import decode, encode_text
from .connection import ConnectionClosed, ProtocolViolation
from .constructors import acknowledge
from .errors import ClamrError, ClamrTimeout, DecodeError, LocalProtocolError, UsageError
from .framing import DEFAULT_MAX_LINE_BYTES, LineBuffer, Overlong, TooDeep, Truncated
from .interrupted import quiet_on_interrupt
from .model import AnyMessage, Message
from .pretty import pretty
from .states import request_kind

__all__ = ["main"]

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_CONNECTION = 0, 1, 2, 3


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="clamr", description="CLAMR speech acts: send, watch, listen.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("send", help="send one message to HOST:PORT and print the replies")
    s.add_argument("address", metavar="HOST:PORT", help="where the peer listens, e.g. 127.0.0.1:7777")
    s.add_argument("message", help="the message (may span lines; '-' reads it from stdin)")
    s.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the final reply")
    s.add_argument("--wait", type=float, default=0.0,
                   help="for a non-request: seconds to keep printing whatever arrives")
    s.add_argument("--pretty", action="store_true", help="print replies over several lines")
    s.add_argument("--tls-ca", metavar="FILE", help="use TLS, trusting the peer's certificate if this CA signed it")
    s.add_argument("--tls-cert", metavar="FILE", help="with --tls-ca: present this client certificate")
    s.add_argument("--tls-key", metavar="FILE", help="the private key of --tls-cert")
    s.add_argument("--token", help="AUTHENTICATE with this token first (as --robot, default: the message's :sender)")
    s.add_argument("--robot", help="the robot id to AUTHENTICATE as (default: the message's :sender)")

    w = sub.add_parser("watch", help="pretty-print a captured stream, one message per line")
    w.add_argument("file", nargs="?", default="-", help="capture file (default: stdin)")
    w.add_argument("--width", type=int, default=80, help="wrap pretty-printed messages at this many columns")
    w.add_argument("--max-line-bytes", type=int, default=DEFAULT_MAX_LINE_BYTES,
                   help=f"report longer lines as LINE_TOO_LONG (default {DEFAULT_MAX_LINE_BYTES})")

    listen = sub.add_parser("listen", help="accept connections and print every message received")
    listen.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    listen.add_argument("--port", type=int, default=0, help="TCP port; 0 picks a free one (default 0)")
    listen.add_argument("--ack", action="store_true", help="answer each request with ACK-LEDGE")
    listen.add_argument("--width", type=int, default=80, help="wrap pretty-printed messages at this many columns")
    listen.add_argument("--max-messages", type=int, default=0, help="exit after this many (0: never)")
    return p


def _address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise UsageError(f"expected HOST:PORT, found {text!r}")
    problem = port_problem(int(port), "HOST:PORT", listening=False)
    if problem is not None:
        raise UsageError(problem)
    return host, int(port)


def _print_message(message: AnyMessage, out: TextIO, as_pretty: bool, width: int = 80) -> None:
    out.write((pretty(message, width) if as_pretty else encode_text(message)) + "\n")
    out.flush()


async def _send(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    host, port = _address(args.address)
    text = sys.stdin.read() if args.message == "-" else args.message
    try:
        message = decode(" ".join(text.split()))
    except DecodeError as exc:
        err.write(f"clamr: bad message: {exc}\n")
        return EXIT_USAGE
    if (args.tls_cert or args.tls_key) and not args.tls_ca:
        raise UsageError("expected --tls-ca with --tls-cert and --tls-key, found none")
    context = client_context(args.tls_ca, args.tls_cert, args.tls_key) if args.tls_ca else None
    robot = args.robot or (str(message.sender) if message.sender is not None else None)
    if args.token is not None and robot is None:
        raise UsageError("expected --robot or a :sender in the message to AUTHENTICATE as, found neither")
    try:
        client = await ClamrClient.connect(host, port, keepalive_s=None, ssl=context)
    except (OSError, ClamrError) as exc:
        if answered_in_plain_text(exc):
            err.write(f"clamr: the peer at {host}:{port} does not speak TLS (it answered in plain text): "
                      f"drop --tls-ca\n")
        else:
            err.write(f"clamr: cannot connect to {host}:{port}: {tls_failure(exc) or exc}\n")
        return EXIT_CONNECTION
    received: list[AnyMessage] = []
    client.stream.observer = lambda direction, event: received.append(event) if direction == "in" else None
    async with client:
        try:
            if args.token is not None:
                assert robot is not None
                await authenticate(client, robot, args.token, timeout_s=args.timeout)
            if request_kind(message) is not None:
                replies = await client.exchange(message, timeout=args.timeout)
                for reply in replies:
                    _print_message(reply, out, args.pretty)
                return EXIT_FAILURE if replies[-1].is_failure else EXIT_OK
            await client.send(message)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + args.wait
            while (left := deadline - loop.time()) > 0:
                try:
                    event = await client.next_incoming(timeout=left)
                except ClamrError:
                    break
                if isinstance(event, (Message,)) or hasattr(event, "messages") or hasattr(event, "condition"):
                    _print_message(event, out, args.pretty)  # type: ignore[arg-type]
                elif isinstance(event, ProtocolViolation):
                    err.write(f";; {event}\n")
                else:
                    break
            return EXIT_OK
        except LocalProtocolError as exc:
            err.write(f"clamr: cannot send that: {exc}\n")
            return EXIT_USAGE
        except ClamrTimeout as exc:
            for came in received:       # what did come is worth seeing: an ACK-LEDGE, a partial answer
                _print_message(came, out, args.pretty)
            err.write(f"clamr: {exc}\n")
            return EXIT_CONNECTION
        except ClamrError as exc:
            why = None if received else await _unanswered(client, host, port, args)
            err.write(f"clamr: {why or exc}\n")
            return EXIT_CONNECTION


async def _unanswered(client: ClamrClient, host: str, port: int, args: argparse.Namespace) -> str | None:
    """What a connection closed before any answer likely means, when it is a matter of TLS; else None."""
    where = f"the peer at {host}:{port}"
    error = client.stream.read_error
    refused = tls_failure(error) if error is not None else None
    if refused is not None:
        return f"{where} refused the connection: {refused}; check --tls-cert and --tls-key"
    if args.tls_ca is None:
        if await speaks_tls(host, port):
            return f"{where} speaks TLS: give --tls-ca"
        return None
    if args.tls_cert is None:
        return (f"{where} closed the TLS connection without answering, as a server does that wants a client "
                f"certificate: give --tls-cert and --tls-key")
    return (f"{where} closed the TLS connection without answering, as a server does that does not accept our "
            f"client certificate: check --tls-cert and --tls-key")


def _watch(args: argparse.Namespace, out: TextIO) -> int:
    source: BinaryIO = sys.stdin.buffer if args.file == "-" else open(args.file, "rb")  # noqa: SIM115
    lines = LineBuffer(args.max_line_bytes)
    bad = 0
    number = 0
    try:
        while True:
            chunk = source.read(64 * 1024)
            lines.feed(chunk)
            while (item := lines.next_line()) is not None:
                number += 1
                if isinstance(item, Overlong):
                    out.write(f";; line {number}: LINE_TOO_LONG: over {item.limit} bytes, skipped\n")
                    bad += 1
                elif isinstance(item, TooDeep):  # only with a depth cap, which watch leaves to decode
                    out.write(f";; line {number}: TOO_DEEP: deeper than {item.limit}, skipped\n")
                    bad += 1
                elif isinstance(item, Truncated):
                    out.write(f";; line {number}: TRUNCATED: {item.partial_bytes} bytes without a line feed\n")
                    bad += 1
                elif item.strip():
                    try:
                        out.write(pretty(decode(item), args.width) + "\n")
                    except DecodeError as exc:
                        out.write(f";; line {number}: {exc.kind}: {exc}\n")
                        bad += 1
            if not chunk:
                break
    finally:
        if source is not sys.stdin.buffer:
            source.close()
    out.flush()
    return EXIT_FAILURE if bad else EXIT_OK


async def _listen(args: argparse.Namespace, out: TextIO) -> int:
    done = asyncio.Event()
    count = 0

    async def handler(stream: ClamrStream) -> None:
        nonlocal count
        out.write(f";; connection from {stream.peername}\n")
        out.flush()
        async for event in stream:
            if isinstance(event, ProtocolViolation):
                out.write(f";; {event}\n")
                out.flush()
                continue
            if isinstance(event, ConnectionClosed):
                break
            _print_message(event, out, True, args.width)
            if args.ack and request_kind(event) is not None:
                await stream.send(acknowledge(event))
            count += 1
            if args.max_messages and count >= args.max_messages:
                done.set()
                return
        out.write(f";; connection from {stream.peername} closed\n")
        out.flush()

    problem = port_problem(args.port, "--port")
    if problem is not None:
        raise UsageError(problem)
    try:
        server = await serve(handler, args.host, args.port, read_timeout_s=None)
    except (OSError, OverflowError) as exc:
        why = cannot_listen(args.host, args.port, exc, host_option="--host", port_option="--port", free="--port 0")
        if why is None:
            raise
        raise UsageError(why) from None
    host, port = server.sockets[0].getsockname()[:2]
    out.write(f"listening on {host}:{port}\n")
    out.flush()
    async with server:
        await done.wait()
    return EXIT_OK


def main(argv: Seq[str] | None = None) -> int:
    """Run the CLI; returns the exit code (141 when stdout's reader went away, 130/143 interrupted)."""
    return quiet_on_interrupt("clamr", lambda: quiet_on_closed_stdout(lambda: _main(argv)))


def _main(argv: Seq[str] | None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    out, err = sys.stdout, sys.stderr
    try:
        if args.command == "send":
            return asyncio.run(_send(args, out, err))
        if args.command == "watch":
            return _watch(args, out)
        return asyncio.run(_listen(args, out))
    except ValueError as exc:
        err.write(f"clamr: {exc}\n")
        return EXIT_USAGE
    except OSError as exc:
        if isinstance(exc, BrokenPipeError) and stdout_reader_gone():
            raise  # our reader left (| head): main ends quietly
        err.write(f"clamr: {exc}\n")
        return EXIT_CONNECTION
