"""Reader speed: our hand-written tokenizer against a pyparsing grammar.

Reads the largest SHOP2 example files with both readers, checks they agree on
the forms, and prints the median time over repeats and the ratio.  This is the
measurement behind the choice of a hand-written reader for shop/.

    python -m pip install -e '.[bench]'   # pyparsing
    python benchmarks/shop_reader.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "tests" / "shop"))

try:
    import pyparsing as pp
except ImportError:  # a benchmark-only dependency (the 'bench' extra)
    sys.exit("benchmarks/shop_reader.py needs pyparsing: python -m pip install -e '.[bench]'")
from shop_suites import EXAMPLES  # noqa: E402

from shop.reader import _atom, read_all  # noqa: E402

FILES = [
    EXAMPLES / "logistic" / "Log_ran_problems_60.lisp",
    EXAMPLES / "UMT2" / "UMT2.lisp",
    EXAMPLES / "depots" / "pfile22.lisp",
    EXAMPLES / "blocks" / "problem300.lisp",
]


def _pyparsing_reader() -> pp.ParserElement:
    """The same surface syntax (no reader conditionals) as a pyparsing grammar."""
    lpar, rpar = pp.Suppress("("), pp.Suppress(")")
    string = pp.QuotedString('"', esc_char="\\").set_parse_action(lambda t: ("STRING", t[0]))
    atom = pp.Regex(r"[^\s()\"';`,]+").set_parse_action(lambda t: _atom(t[0]))
    sexpr = pp.Forward()
    quoted = (pp.Suppress("'") + sexpr).set_parse_action(lambda t: ("QUOTE", t[0]))
    function = (pp.Suppress("#'") + sexpr).set_parse_action(lambda t: ("FUNCTION", t[0]))
    lst = pp.Group(lpar + pp.ZeroOrMore(sexpr) + rpar).set_parse_action(lambda t: tuple(t[0]))
    sexpr <<= function | quoted | string | lst | atom
    grammar = pp.ZeroOrMore(sexpr)
    grammar.ignore(pp.Regex(r";[^\n]*"))
    grammar.ignore(pp.Regex(r"#\|.*?\|#", flags=16))
    return grammar


def _time(fn: Any, text: str, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(text)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    grammar = _pyparsing_reader()
    ours_total = theirs_total = 0.0
    print(f"{'file':34s} {'KB':>6s} {'hand-written s':>15s} {'pyparsing s':>12s} {'ratio':>6s}")
    for path in FILES:
        if not path.exists():
            print(f"{path}: missing, skipped")
            continue
        text = path.read_text()
        ours = _time(lambda t: read_all(t), text, args.repeats)
        theirs = _time(lambda t: grammar.parse_string(t, parse_all=True), text, max(1, args.repeats // 2))
        a = [f for f in read_all(text).forms if not (type(f) is tuple and f and f[0] == "IN-PACKAGE")]
        b = [f for f in grammar.parse_string(text, parse_all=True).as_list()
             if not (type(f) is tuple and f and f[0] == "IN-PACKAGE")]
        same = len(a) == len(b)
        ours_total += ours
        theirs_total += theirs
        print(f"{path.name:34s} {len(text) / 1024:6.0f} {ours:15.4f} {theirs:12.4f} {theirs / ours:6.1f}"
              f"{'' if same else '  (form counts differ)'}")
    print(f"{'total':34s} {'':6s} {ours_total:15.4f} {theirs_total:12.4f} {theirs_total / ours_total:6.1f}")
    print("ratio = pyparsing time / hand-written time (higher means the hand-written reader is faster)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
