"""``python -m shop DOMAIN PROBLEM [PROBLEM-NAME]``: plan from SHOP2 files.

Exit status: 0 a plan was found, 1 no plan (it says so on stderr), 2 bad input
(``file:line:column: message`` on stderr) or a planning error, 130 after
Ctrl-C and 143 after SIGTERM (one line, ``shop: interrupted``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import select
import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType

from .errors import ShopError, ShopSyntaxError
from .loader import Library, load_source
from .model import IMMEDIATE, INOP, ORDERED, TASK, UNORDERED, Domain, Problem
from .observe import find_plans_observed
from .planner import WHICH_VALUES, find_plans
from .printer import format_plans_lisp, format_step, wrap_sexpr
from .terms import Dotted, Term
from .trace import Tracer, parse_kinds
from .tree_format import TREE_FORMATS, print_trees

__all__ = ["main"]


def _cost_bound(text: str) -> bool | float:
    """``--optimize-cost``'s value: T (no bound) or a number."""
    if text.lower() in ("t", "true"):
        return True
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T or a number, found {text!r}") from None


_UNITS = {"": 1, "K": 1 << 10, "KIB": 1 << 10, "M": 1 << 20, "MIB": 1 << 20, "G": 1 << 30, "GIB": 1 << 30}


def _size(text: str) -> int:
    """``--mem-limit``'s value: ``64M``, ``512K``, ``1G`` or bytes."""
    m = re.fullmatch(r"\s*(\d+)\s*([A-Za-z]*)\s*", text)
    if not m or m.group(2).upper() not in _UNITS or int(m.group(1)) == 0:
        raise argparse.ArgumentTypeError(f"expected a size such as 64M, 512K or 1G, found {text!r}")
    return int(m.group(1)) * _UNITS[m.group(2).upper()]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shop", description="Plan with a SHOP2 domain and problem file.")
    p.add_argument("domain", help="file defining the domain (may also hold the problems)")
    p.add_argument("problem", help="file defining the problem(s); may be the domain file")
    p.add_argument("name", nargs="?", help="problem name (default: the only or last problem)")
    p.add_argument("--which", default="first", choices=WHICH_VALUES,
                   help="which plans to find, as SHOP2's find-plans :which (default: first)")
    p.add_argument("--optimize-cost", nargs="?", const=True, default=False, type=_cost_bound, metavar="BOUND",
                   help="branch and bound on plan cost (optionally only plans with cost <= BOUND)")
    p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="stop planning after SECONDS and print the plans found so far (default: no limit)")
    p.add_argument("--mem-limit", type=_size, default=None, metavar="SIZE",
                   help="cap what each evaluation of the domain's Lisp allocates, e.g. 64M (default 256M); "
                        "over it the run stops with a memory-limit error")
    p.add_argument("--tree", action="store_true", help="also print the plan tree")
    p.add_argument("--stats", action="store_true", help="print expansions, inferences and time on stderr")
    p.add_argument("--format", choices=("lisp", "steps", "json"), default="lisp",
                   help="lisp: the plan list as SHOP2 prints it; steps: one step per line; json: for programs "
                        "(default: lisp)")
    p.add_argument("--with-costs", action="store_true", help="lisp format: each step followed by its cost")
    p.add_argument("--no-check", action="store_true",
                   help="the default, kept for old scripts: read the files as SHOP2 does (findings are warnings)")
    p.add_argument("--strict", action="store_true",
                   help="make the static checks' findings (undefined tasks, arities, odd method bodies, Lisp we "
                        "cannot run) errors instead of warnings")
    p.add_argument("--lisp", action="append", default=[], metavar="FILE",
                   help="load a Lisp file of functions and parameters before the domain, as SHOP2's load "
                        "(repeatable)")
    p.add_argument("--explain", action="store_true",
                   help="when there is no plan, say why (on stderr; in the document with --format json)")
    p.add_argument("--trace", type=_trace_kinds, default=None, metavar="tasks|methods|operators|all",
                   help="print the search as it goes on stderr (kinds may be combined with commas)")
    p.add_argument("--trace-limit", type=int, default=2000, metavar="LINES",
                   help="stop tracing after this many lines (default 2000)")
    p.add_argument("--tree-format", choices=TREE_FORMATS, default=None,
                   help="print the plan tree instead of the plan: a rich tree, Graphviz DOT or JSON")
    return p


def _warn(err: ShopSyntaxError) -> None:
    print(f"warning: {err}", file=sys.stderr)


def _trace_kinds(text: str) -> frozenset[str]:
    try:
        return parse_kinds(text)
    except ShopError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI and return its exit status; 141 when stdout's reader went away (``| head``)."""
    try:
        try:
            return _main_interruptible(argv)
        finally:
            sys.stdout.flush()  # the last lines (or --help, before its SystemExit) may still be buffered
    except BrokenPipeError:
        if not _stdout_reader_gone():
            raise
        return 141  # 128 + SIGPIPE, as a shell reports a tool stopped by a closed pipe


def _main_interruptible(argv: Sequence[str] | None) -> int:
    """``_main``, ended by Ctrl-C or SIGTERM in one line with 128 + the signal's number, as a shell reports it.

    (``clamr.interrupted`` does the same for the other commands.)  SIGTERM is
    made to raise ``KeyboardInterrupt`` as Ctrl-C does, so the search stops
    where it is either way; nothing of shop's outlives it.
    """
    received: list[int] = []

    def on_sigterm(signum: int, frame: FrameType | None) -> None:
        received.append(signum)
        signal.default_int_handler(signum, frame)   # what Ctrl-C does: KeyboardInterrupt, wherever the search is

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, on_sigterm) if main_thread else None
    try:
        try:
            return _main(argv)
        except KeyboardInterrupt:
            print("shop: interrupted", file=sys.stderr, flush=True)
            return 128 + (received[0] if received else signal.SIGINT)
    except KeyboardInterrupt:   # a second signal while the first was being reported
        return 128 + (received[0] if received else signal.SIGINT)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


def _stdout_reader_gone() -> bool:
    """True, with stdout pointed at /dev/null, when stdout is a pipe nobody reads any more.

    (``clamr.closed_stdout`` does the same for the other commands; shop imports nothing of ours.)
    """
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return False
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    if not any(ev & (select.POLLERR | select.POLLHUP) for _fd, ev in poller.poll(0)):
        return False
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)  # the interpreter's last flush at exit goes nowhere instead of failing again
    os.close(devnull)
    return True


def _task_names(net: Term) -> list[str]:
    """The names of the tasks in a processed task network, in order."""
    items: tuple[Term, ...] = net.items if type(net) is Dotted else net if type(net) is tuple else ()
    if not items:
        return []
    if items[0] in (ORDERED, UNORDERED):
        return [name for sub in items[1:] for name in _task_names(sub)]
    if items[0] == TASK:
        rest = items[2:] if len(items) > 2 and items[1] == IMMEDIATE else items[1:]
        return [str(rest[0])] if rest else []
    return []


def _tasks_not_in_domain(domain: Domain, problem: Problem, path: str) -> str | None:
    """A problem written for another domain, said as such (the planner would only say 'No method for task X')."""
    missing = [name for name in dict.fromkeys(_task_names(problem.tasks))
               if name != INOP and name not in domain.methods and name not in domain.operators]
    if not missing:
        return None
    other = (f" (the problem names the domain {problem.domain_name})"
             if problem.domain_name and problem.domain_name != domain.name else "")
    tasks = ", ".join(domain.methods) or "none"
    operators = ", ".join(name for name in domain.operators if name != INOP) or "none"
    return (f"problem {problem.name}{other} asks for {', '.join(missing)}, which the domain {domain.name} loaded from "
            f"{path} does not define; it defines the tasks {tasks} and the operators {operators}")


def _print_no_tree(fmt: str, pname: str, timed_out: bool) -> None:
    """Where the tree would have gone, say there is none: a picture that says so (dot), or a line.

    An empty stdout would leave ``| dot -Tpng`` to fail over its input, or a
    terminal blank, with the reason only on stderr.
    """
    why = f"no plan found for problem {pname}" + (" (time limit reached)" if timed_out else "") + ", so no plan tree"
    if fmt == "dot":
        label = why.replace("\\", "\\\\").replace('"', '\\"')
        name = pname.replace("\\", "\\\\").replace('"', '\\"')
        print(f'digraph "{name}" {{\n  label="{label}"; labelloc=t;\n}}')
    else:
        print(why)


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    try:
        lib = Library()
        for path in args.lisp:
            lib.load_lisp(path)
        warn = None if args.strict else _warn
        load_source(args.domain, lib, warn=warn)
        if args.problem != args.domain:
            load_source(args.problem, lib, warn=warn)
        if not lib.problems:
            raise ShopSyntaxError("no problem (defproblem/make-problem) found", args.problem)
        if args.name:
            pname = args.name.upper()
            if pname not in lib.problems:
                raise ShopSyntaxError(f"no problem named {pname}; found {', '.join(lib.problems)}",
                                      args.problem)
        else:
            pname = list(lib.problems)[-1]
        problem = lib.problems[pname]
        dname = problem.domain_name if problem.domain_name in lib.domains else lib.last_domain
        if dname is None:
            raise ShopSyntaxError("no domain (defdomain) found", args.domain)
        domain = lib.domains[dname]
        mismatch = _tasks_not_in_domain(domain, problem, args.domain)
        if mismatch is not None:
            raise ShopError(mismatch)
        if args.explain or args.trace:
            tracer = Tracer(args.trace, sys.stderr, limit=args.trace_limit) if args.trace else None
            result = find_plans_observed(domain, problem, explain=args.explain, tracer=tracer, which=args.which,
                                         optimize_cost=args.optimize_cost, time_limit_s=args.time_limit,
                                         trace=sys.stderr, memory_bytes=args.mem_limit)
        else:
            result = find_plans(domain, problem, which=args.which, optimize_cost=args.optimize_cost,
                                time_limit_s=args.time_limit, trace=sys.stderr, memory_bytes=args.mem_limit)
    except ShopSyntaxError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except ShopError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.stats:
        s = result.stats
        print(f"plans: {len(result.plans)}  expansions: {s.expansions}  inferences: {s.inferences}  "
              f"seconds: {s.seconds:.4f}" + ("  (time limit reached)" if result.timed_out else ""),
              file=sys.stderr)
    if args.tree_format is not None and not result.plans and args.tree_format != "json":
        _print_no_tree(args.tree_format, pname, result.timed_out)
    elif args.tree_format is not None:
        print_trees(result.plans, args.tree_format, pname)
    elif args.format == "json":
        doc = {
            "problem": pname, "domain": domain.name,
            "plans": [{"steps": [format_step(s) for s in p.steps],
                       "full_steps": [format_step(s) for s in p.full_steps],
                       "cost": p.cost,
                       **({"tree": [n.to_json() for n in p.tree]} if args.tree else {})}
                      for p in result.plans],
            **({"diagnosis": result.diagnosis.to_json()} if result.diagnosis is not None else {}),
            "stats": {"expansions": result.stats.expansions, "inferences": result.stats.inferences,
                      "seconds": result.stats.seconds},
            "timed_out": result.timed_out,
        }
        print(json.dumps(doc, indent=1))
    elif args.format == "steps":
        for p in result.plans[:1] if args.which == "first" else result.plans:
            for step in p.steps:
                print(format_step(step))
            if args.which != "first":
                print()
        if args.tree and result.plans:
            print("plan tree: " + " ".join(n.to_sexpr() for n in result.plans[0].tree), file=sys.stderr)
    else:
        print(format_plans_lisp(result.plans, with_costs=args.with_costs))
        if args.tree:
            print("Plan trees:")
            print(wrap_sexpr("(" + " ".join("(" + " ".join(n.to_sexpr() for n in p.tree) + ")"
                                            for p in result.plans) + ")", 80))
    if not result.plans:
        why = " (time limit reached)" if result.timed_out else ""
        print(f"no plan found for problem {pname}{why}", file=sys.stderr)
        if result.diagnosis is not None and args.format != "json":
            print(result.diagnosis.format(), file=sys.stderr)
        return 1
    return 0
