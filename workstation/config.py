"""The workstation's settings, shared by the CLI, the test helpers and the server."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from workstation.errors import SetupError

__all__ = ["WorkstationConfig", "PLANNERS"]

PLANNERS = ("embedded", "fork", "sbcl", "sbcl-pool")


@dataclass(frozen=True)
class WorkstationConfig:
    """Every knob of the server. Defaults suit one workstation serving a few robots."""

    host: str = "127.0.0.1"
    port: int = 0
    planner: str = "embedded"
    #: Directory of .lisp domain files; None: shop/domains (else workstation/domains).
    domains_dir: Path | None = None
    #: Where problem files are written; None: a temporary directory removed at exit.
    workdir: Path | None = None
    #: Keep each request's problem file after answering (default: delete it).
    keep_files: bool = False
    #: Per-request planning time limit, seconds.
    timeout_s: float = 30.0
    #: Planner slots (processes); None: the backend's default.
    concurrency: int | None = None
    #: embedded: planning time a request may take in the server itself (holding up the other
    #: connections meanwhile) before it goes to a worker process, ms; 0: always a worker.
    inline_budget_ms: float = 5.0
    #: Recent answers kept so that a request asked again (same :sender and :id) is answered
    #: without planning again: at most this many, this many bytes, this many seconds old.
    answer_cache_count: int = 10_000
    answer_cache_bytes: int = 64 * 1024 * 1024
    answer_cache_age_s: float = 600.0
    #: Requests allowed to wait for a slot before new ones are refused as busy.
    queue_limit: int = 32
    #: Longest CLAMR line accepted, bytes.
    max_line_bytes: int = 1024 * 1024
    #: Messages per second per connection (token bucket) and the burst allowed.
    rate_per_s: float = 50.0
    rate_burst: int = 100
    #: Requests one connection may have in flight at once.
    max_in_flight_per_connection: int = 16
    #: A connection that sends nothing for this long is closed.
    idle_timeout_s: float = 600.0
    #: A peer that does not read its answers for this long is disconnected.
    write_timeout_s: float = 30.0
    #: On shutdown, how long in-flight requests may finish before they are failed.
    shutdown_grace_s: float = 5.0
    #: SBCL backends.
    shop2_home: str | None = None
    sbcl: str | None = None
    sbcl_mode: str = "core"
    cache_dir: str | None = None
    dynamic_space_mb: int = 4096
    control_stack: str = "256MB"
    #: fork backend: the planner command (default: python -m shop).
    fork_command: tuple[str, ...] | None = None
    #: embedded: companion Lisp files (functions, parameters) loaded before every domain, as SHOP2's load.
    lisp_files: tuple[Path, ...] = ()
    #: Refuse a domain file our static checks find odd (``--strict``); by default they are warnings in the log,
    #: as ``python -m shop`` reads files.
    strict_domains: bool = False
    #: Cap on a planner's stdout for one request, bytes.
    max_planner_output_bytes: int = 16 * 1024 * 1024
    #: Name the workstation uses as :sender.
    name: str = "workstation"
    #: TLS: serve CLAMR over TLS only, with this certificate and key (PEM files).
    tls_cert: Path | None = None
    tls_key: Path | None = None
    #: Mutual TLS: require a client certificate signed by this CA.
    tls_client_ca: Path | None = None
    #: Per-robot tokens (``ROBOT-ID TOKEN`` lines): every connection authenticates first.
    tokens_file: Path | None = None
    #: A peer that does not authenticate this soon after connecting is refused.
    auth_timeout_s: float = 10.0
    #: Connections allowed at once from one address; None: no cap.
    max_connections_per_host: int | None = 16
    #: A line started by a peer must end within this long (against one-byte-a-second peers).
    line_deadline_s: float = 30.0
    #: Connections allowed at once across all addresses (each holds a file descriptor and buffers).
    max_connections: int = 256
    #: Planner slots one sender (robot) may hold at once; None: all but one (at least 1), so a robot
    #: with nothing running always finds a slot however hard another one floods.
    sender_slots: int | None = None
    #: Set by the ``--processes`` supervisor in each server process it starts: take the connections it
    #: hands over on this descriptor (a Unix socket) instead of listening, write this process's counts
    #: into its slot of this load file, share kept answers through this store, and say which process
    #: this is.
    handoff_fd: int | None = None
    process_loads: Path | None = None
    shared_answers: Path | None = None
    process_index: int | None = None
    process_count: int = 1

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise SetupError(f"expected --planner to be one of {', '.join(PLANNERS)}, found {self.planner!r}")
        self._check_numbers()
        if self.timeout_s <= 0:
            raise SetupError(f"expected a positive timeout, found {self.timeout_s}")
        if self.concurrency is not None and self.concurrency < 1:
            raise SetupError(f"expected --concurrency (or --pool-size) of at least 1, found {self.concurrency}")
        if self.inline_budget_ms < 0:
            raise SetupError(f"expected --inline-ms to be 0 or more, found {self.inline_budget_ms:g}")
        if self.answer_cache_count < 0 or self.answer_cache_bytes < 0 or self.answer_cache_age_s < 0:
            raise SetupError("expected --answer-cache, --answer-cache-bytes and --answer-cache-age to be 0 or more "
                             f"(0 turns the cache off), found {self.answer_cache_count}, "
                             f"{self.answer_cache_bytes} and {self.answer_cache_age_s:g}")
        if self.lisp_files and self.planner != "embedded":
            raise SetupError(f"expected --lisp with the embedded planner, found --planner {self.planner} "
                             "(the other planners do not load companion Lisp files)")
        for path in self.lisp_files:
            if not path.is_file():
                raise SetupError(f"expected --lisp to name a Lisp file, found no file {path}")
        if self.sbcl_mode not in ("core", "fasl"):
            raise SetupError(f"expected --sbcl-mode core or fasl, found {self.sbcl_mode!r}")
        if (self.tls_cert is None) != (self.tls_key is None):
            raise SetupError("expected --tls-cert and --tls-key together, found only one")
        if self.tls_client_ca is not None and self.tls_cert is None:
            raise SetupError("expected --tls-cert and --tls-key with --tls-client-ca (mutual TLS is TLS first), "
                             "found neither")
        if self.max_connections_per_host is not None and self.max_connections_per_host < 1:
            raise SetupError(f"expected --max-connections-per-host of at least 1, found "
                             f"{self.max_connections_per_host}")
        if self.max_connections < 1:
            raise SetupError(f"expected --max-connections of at least 1, found {self.max_connections}")
        if self.sender_slots is not None and self.sender_slots < 1:
            raise SetupError(f"expected --sender-slots of at least 1, found {self.sender_slots}")
        if self.handoff_fd is not None and (self.process_index is None or self.process_loads is None):
            raise SetupError("expected --process-index and --process-loads with --handoff-fd (the supervisor sets "
                             "all three), found only --handoff-fd")
        if self.line_deadline_s <= 0 or self.auth_timeout_s <= 0:
            raise SetupError(f"expected a positive --line-deadline and auth timeout, found "
                             f"{self.line_deadline_s:g} and {self.auth_timeout_s:g}")

    def _check_numbers(self) -> None:
        """Refuse a number that would make a knob do nothing or something odd, naming its CLI option."""
        positive: tuple[tuple[str, float], ...] = (
            ("--timeout", self.timeout_s), ("--rate", self.rate_per_s), ("--idle-timeout", self.idle_timeout_s),
            ("--line-deadline", self.line_deadline_s), ("the write timeout", self.write_timeout_s),
            ("the auth timeout", self.auth_timeout_s),
        )
        for option, value in positive:
            finite = option in ("--timeout", "--rate")  # elsewhere inf means "never"
            if not (value > 0 and (math.isfinite(value) or not finite)):  # NaN fails every comparison
                raise SetupError(f"expected {option} to be a positive number of "
                                 f"{'messages a second' if option == '--rate' else 'seconds'}, found {value:g}")
        for option, value in (("--shutdown-grace", self.shutdown_grace_s), ("--inline-ms", self.inline_budget_ms),
                              ("--answer-cache-age", self.answer_cache_age_s)):
            if not value >= 0:
                raise SetupError(f"expected {option} to be 0 or more, found {value:g}")
        at_least: tuple[tuple[str, int, int, str], ...] = (
            ("--queue", self.queue_limit, 0, "0 (no waiting) or more requests"),
            ("--burst", self.rate_burst, 0, "0 or more messages"),
            ("--max-line-bytes", self.max_line_bytes, 1, "at least 1 byte"),
            ("--dynamic-space-mb", self.dynamic_space_mb, 1, "at least 1 MB"),
            ("the in-flight cap per connection", self.max_in_flight_per_connection, 1, "at least 1 request"),
            ("the planner output cap", self.max_planner_output_bytes, 1, "at least 1 byte"),
            ("the process count", self.process_count, 1, "at least 1"),
        )
        for option, number, least, what in at_least:
            if number < least:
                raise SetupError(f"expected {option} to be {what}, found {number}")
