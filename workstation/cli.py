"""``python -m workstation``: run the planning server until SIGINT or SIGTERM.

The first line on stdout is ``listening on HOST:PORT`` (the real port when
``--port 0``), flushed at once so scripts can read it. Request lines go to
stderr. Exit status 2 when it cannot start; after SIGINT (Ctrl-C) or SIGTERM
it lets in-flight plans finish (``--shutdown-grace``), says
``workstation: interrupted; shutting down`` and exits 130 or 143.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import os
import shlex
import signal
import sys
from pathlib import Path
from typing import Any

from clamr.cannot_listen import cannot_listen, port_problem
from clamr.closed_stdout import quiet_on_closed_stdout, stdout_reader_gone
from clamr.interrupted import first_signal, interrupted_status, note_signal, quiet_on_interrupt
from workstation.config import PLANNERS, WorkstationConfig
from workstation.errors import SetupError, WorkstationError
from workstation.server import WorkstationServer
from workstation.supervisor import run_supervised

__all__ = ["main", "build_parser", "config_from_args"]


_UNITS = {"": 1, "K": 1024, "M": 1024 ** 2, "G": 1024 ** 3}


def _size(text: str) -> int:
    """``64M`` -> 67108864 (K, M, G: powers of 1024; a plain number is bytes)."""
    digits, unit = text.strip().upper().rstrip("B"), ""
    if digits and digits[-1] in _UNITS:
        digits, unit = digits[:-1], digits[-1]
    if not digits.isdigit():
        raise argparse.ArgumentTypeError(f"expected a size such as 65536, 512K or 64M, found {text!r}")
    return int(digits) * _UNITS[unit]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="workstation",
                                description="CLAMR planning server for robots (SHOP2 HTN planning).")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=5150, help="TCP port; 0 picks a free one (default 5150)")
    p.add_argument("--planner", choices=PLANNERS, default="embedded", help="planner backend (default embedded)")
    p.add_argument("--domains", type=Path, help="directory of .lisp domain files (default: the shipped domains)")
    p.add_argument("--workdir", type=Path, help="where problem files are written (default: a temporary directory)")
    p.add_argument("--keep-files", action="store_true", help="keep each request's problem file")
    p.add_argument("--timeout", type=float, default=30.0, help="per-request planning time limit, seconds (default 30)")
    p.add_argument("--concurrency", type=int, help="planner slots (default: 2, or up to 4 embedded workers)")
    p.add_argument("--inline-ms", type=float, default=5.0,
                   help="embedded: ms a request may plan in the server itself before it goes to a "
                        "worker process; 0: always a worker (default 5)")
    p.add_argument("--answer-cache", type=int, default=10_000, metavar="N",
                   help="recent answers kept so that a request asked again (same :sender and :id) is answered "
                        "without planning again (default 10000; 0: off)")
    p.add_argument("--answer-cache-bytes", type=_size, default=64 * 1024 * 1024, metavar="SIZE",
                   help="most memory those answers may take, e.g. 64M (default 64M)")
    p.add_argument("--answer-cache-age", type=float, default=600.0, metavar="S",
                   help="forget an answer after S seconds (default 600)")
    p.add_argument("--pool-size", type=int, help="sbcl-pool: number of warm SBCL processes (same as --concurrency)")
    p.add_argument("--queue", type=int, default=32, help="requests that may wait for a slot before 'busy' (default 32)")
    p.add_argument("--max-line-bytes", type=int, default=1024 * 1024, help="longest message accepted (default 1 MiB)")
    p.add_argument("--rate", type=float, default=50.0, help="messages per second per connection (default 50)")
    p.add_argument("--burst", type=int, default=100, help="message burst per connection (default 100)")
    p.add_argument("--idle-timeout", type=float, default=600.0, help="close connections silent this long (s)")
    p.add_argument("--shutdown-grace", type=float, default=5.0, help="seconds in-flight plans get at shutdown")
    p.add_argument("--shop2-home", help="SHOP2 source tree (default $SHOP2_HOME, else ../shared/third_party/shop2)")
    p.add_argument("--sbcl", help="SBCL executable (default: sbcl on PATH)")
    p.add_argument("--sbcl-mode", choices=("core", "fasl"), default="core",
                   help="sbcl: start from a cached core (default) or load compiled files per fork, as the paper did")
    p.add_argument("--cache-dir", help="where compiled SHOP2 is cached (default ~/.cache/khepera-workstation)")
    p.add_argument("--dynamic-space-mb", type=int, default=4096, help="SBCL heap, MB (default 4096)")
    p.add_argument("--control-stack", default="256MB", help="SBCL control stack (default 256MB)")
    p.add_argument("--fork-command", help="fork: planner command line (default: python -m shop)")
    p.add_argument("--lisp", action="append", default=[], type=Path, metavar="FILE",
                   help="embedded: load a Lisp file of functions and parameters before every domain, as SHOP2's "
                        "load (repeatable)")
    p.add_argument("--strict", action="store_true",
                   help="refuse to start with a domain file our planner's static checks find odd (undefined "
                        "tasks, arities, odd method bodies); by default these are warnings in the log, as "
                        "python -m shop reads files")
    p.add_argument("--quiet", action="store_true", help="do not log requests")
    _add_process_options(p)
    sec = p.add_argument_group("security (see 'Running on a real network' in the README)")
    sec.add_argument("--tls-cert", type=Path, metavar="FILE",
                     help="serve CLAMR over TLS only, with this PEM certificate")
    sec.add_argument("--tls-key", type=Path, metavar="FILE", help="the PEM private key of --tls-cert")
    sec.add_argument("--tls-client-ca", type=Path, metavar="FILE",
                     help="mutual TLS: require client certificates signed by this CA")
    sec.add_argument("--tokens", type=Path, metavar="FILE",
                     help="per-robot tokens, 'ROBOT-ID TOKEN' a line (# comments): every connection authenticates")
    sec.add_argument("--max-connections-per-host", type=int, default=16, metavar="N",
                     help="connections at once from one address (default 16; 0: no cap, e.g. behind a proxy, "
                          "where every robot has the proxy's address)")
    sec.add_argument("--line-deadline", type=float, default=30.0, metavar="S",
                     help="a started line must end within S seconds, or the peer is cut (default 30)")
    _add_sharing_options(sec)
    return p


def _add_sharing_options(group: argparse._ArgumentGroup) -> None:
    """How the workstation is shared: connections in all, and planner slots per robot."""
    group.add_argument("--max-connections", type=int, default=256, metavar="N",
                       help="connections at once across all addresses (default 256); over it, a 'limit' failure")
    group.add_argument("--sender-slots", type=int, metavar="N",
                       help="planner slots one robot may hold at once (default: all but one, at least 1), so "
                            "another robot always finds one free")


def _add_process_options(p: argparse.ArgumentParser) -> None:
    """``--processes``, and the options the supervisor gives each process it starts (not for users)."""
    p.add_argument("--processes", type=int, default=1, metavar="N",
                   help="server processes behind the port, each new connection to the one serving the fewest, "
                        "to plan on N cores; 0: one per CPU (default 1; see docs/workstation.md)")
    p.add_argument("--process-index", type=int,
                   help="internal: which server process this is (set by the --processes supervisor)")
    p.add_argument("--process-count", type=int, default=1,
                   help="internal: how many server processes share the port (set by the supervisor)")
    p.add_argument("--shared-answers", type=Path,
                   help="internal: the answer store the server processes share (set by the supervisor)")
    p.add_argument("--handoff-fd", type=int,
                   help="internal: take connections from the supervisor on this descriptor instead of listening")
    p.add_argument("--process-loads", type=Path,
                   help="internal: the file where each server process counts its connections (set by the "
                        "supervisor)")


def process_count(args: argparse.Namespace) -> int:
    """How many server processes ``--processes`` asks for (0: one per CPU)."""
    if args.processes < 0:
        raise SetupError(f"expected --processes to be 0 (one per CPU) or more, found {args.processes}")
    return args.processes or os.cpu_count() or 1


def _process_settings(args: argparse.Namespace) -> dict[str, Any]:
    return {"handoff_fd": args.handoff_fd, "process_loads": args.process_loads,
            "shared_answers": args.shared_answers, "process_index": args.process_index,
            "process_count": args.process_count}


def _sharing_settings(args: argparse.Namespace) -> dict[str, Any]:
    return {"max_connections": args.max_connections, "sender_slots": args.sender_slots}


def config_from_args(args: argparse.Namespace) -> WorkstationConfig:
    if args.pool_size is not None and args.pool_size < 1:    # else 0 would fall back to --concurrency unseen
        raise SetupError(f"expected --pool-size of at least 1, found {args.pool_size}")
    return WorkstationConfig(
        host=args.host, port=args.port, planner=args.planner, domains_dir=args.domains, workdir=args.workdir,
        keep_files=args.keep_files, timeout_s=args.timeout, concurrency=args.pool_size or args.concurrency,
        queue_limit=args.queue, max_line_bytes=args.max_line_bytes, rate_per_s=args.rate, rate_burst=args.burst,
        idle_timeout_s=args.idle_timeout, shutdown_grace_s=args.shutdown_grace, shop2_home=args.shop2_home,
        sbcl=args.sbcl, sbcl_mode=args.sbcl_mode, cache_dir=args.cache_dir, dynamic_space_mb=args.dynamic_space_mb,
        control_stack=args.control_stack, inline_budget_ms=args.inline_ms,
        answer_cache_count=args.answer_cache, answer_cache_bytes=args.answer_cache_bytes,
        answer_cache_age_s=args.answer_cache_age,
        fork_command=tuple(shlex.split(args.fork_command)) if args.fork_command else None,
        tls_cert=args.tls_cert, tls_key=args.tls_key, tls_client_ca=args.tls_client_ca, tokens_file=args.tokens,
        max_connections_per_host=args.max_connections_per_host or None, line_deadline_s=args.line_deadline,
        lisp_files=tuple(path.resolve() for path in args.lisp), strict_domains=args.strict,
        **_sharing_settings(args), **_process_settings(args),
    )


async def _serve(config: WorkstationConfig, quiet: bool) -> int:
    server = WorkstationServer(config)
    server.log.enabled = not quiet
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()

    def on_signal(signum: int) -> None:
        note_signal(signum)
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, on_signal, sig)
    try:
        host, port = await server.start()
    except WorkstationError as exc:
        print(f"workstation: {exc}", file=sys.stderr, flush=True)
        return 2
    settle_heap()
    try:
        print(f"listening on {host}:{port}", flush=True)
        server.log.notice(f"planner {server.backend.name}, domains {', '.join(server.registry.names()) or 'none'} "
                          f"from {server.registry.directory}; problem files in {server.workdir}")
        mutual = " with client certificates" if config.tls_client_ca else ""
        link = f"TLS{mutual}" if server.security.ssl else "plain TCP"
        auth = f", {len(server.security.tokens)} robot tokens" if server.security.tokens is not None else ""
        server.log.notice(f"link: {link}{auth}")
        for warning in server.security.warnings:
            server.log.notice(f"warning: {warning}")
        await stop.wait()
    finally:
        if first_signal() is None:
            server.log.notice("shutting down")
        else:
            print("workstation: interrupted; shutting down", file=sys.stderr, flush=True)
        await server.close()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(Exception):
                loop.remove_signal_handler(sig)
    return 0 if first_signal() is None else interrupted_status()


def settle_heap() -> None:
    """Once started, move what the process holds for good out of the cyclic collector's way (issue 25).

    Modules, the parsed domains and the in-server planner's tables are
    tens of thousands of objects that live as long as the process; every
    full collection walked all of them again, 35-110 ms of CPU with the loop held
    (measured under 100 robots; the worst of a run's pauses, inside a
    robot's p99). Collected once, then frozen (``gc.freeze``, as the
    planner workers do), they are never walked again; the collector itself
    is left running, and everything made afterwards (requests, kept
    answers, a domain read again) is collected as before. Only the server
    process does this, not :class:`~workstation.server.WorkstationServer`,
    which tests run inside their own process.
    """
    gc.collect()
    gc.freeze()


def main(argv: list[str] | None = None) -> int:
    """Run the server; 2 when it cannot start, 141 when stdout's reader went away (``| head``), 130/143 stopped."""
    return quiet_on_interrupt("workstation", lambda: quiet_on_closed_stdout(lambda: _main(argv)))


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    problem = port_problem(args.port, "--port")
    if problem is not None:
        print(f"workstation: error: {problem}", file=sys.stderr, flush=True)
        return 2
    try:
        config = config_from_args(args)
        if (processes := process_count(args)) > 1:
            return run_supervised(sys.argv[1:] if argv is None else argv, processes, config.host, config.port,
                                  config.workdir, config.shutdown_grace_s)
        return asyncio.run(_serve(config, args.quiet))
    except WorkstationError as exc:
        print(f"workstation: {exc}", file=sys.stderr, flush=True)
        return 2
    except (OSError, OverflowError) as exc:
        if isinstance(exc, BrokenPipeError) and stdout_reader_gone():
            raise
        print(f"workstation: {_cannot_start(args.host, args.port, exc)}", file=sys.stderr, flush=True)
        return 2


def _cannot_start(host: str, port: int, exc: OSError | OverflowError) -> str:
    """One line for a start-up failure of the operating system's making (mostly: the port)."""
    if isinstance(exc, OSError) and exc.filename:     # a file or folder of ours, not the socket
        return f"cannot start: {exc.strerror or exc} ({exc.filename})"
    listening = cannot_listen(host, port, exc, host_option="--host", port_option="--port", free="--port 0")
    return listening or f"cannot start: {getattr(exc, 'strerror', None) or exc}"
