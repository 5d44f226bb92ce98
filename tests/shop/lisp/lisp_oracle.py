"""Run Lisp expressions under our interpreter and under SBCL, and print both alike.

Each expression's value is printed with ``prin1`` (``ERROR`` when it
signals an error), so the two printed lists compare directly.  SBCL runs
once for a whole batch of expressions, with line breaking turned off.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from shop.lisp import Limits, LispError, LispProgram, LispRuntimeError, prin1_to_string, read_program
from shop.lisp.values import from_term

HAVE_SBCL = shutil.which("sbcl") is not None
SKIP_REASON = "sbcl is not installed (apt-get install sbcl), so our interpreter cannot be compared with it"

_MARK = "@@VALUE@@"

_PRELUDE = """
(setf *print-right-margin* 1000000)
(defmacro show (form)
  `(progn (write-line "@@VALUE@@")
          (write-line (handler-case (prin1-to-string ,form) (error () "ERROR")))))
"""


def sbcl_values(exprs: list[str], prelude: str = "") -> list[str]:
    """What SBCL prints for each of EXPRS (one process for the batch)."""
    body = "\n".join(f"(show {e})" for e in exprs)
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "batch.lisp"
        script.write_text(_PRELUDE + prelude + "\n" + body + "\n", encoding="utf-8")
        proc = subprocess.run(["sbcl", "--script", str(script)], capture_output=True, text=True, timeout=300)
    chunks = proc.stdout.split(_MARK + "\n")[1:]
    values = [c[:-1] if c.endswith("\n") else c for c in chunks]
    if len(values) != len(exprs):
        raise AssertionError(f"SBCL printed {len(values)} values for {len(exprs)} expressions; "
                             f"stderr: {proc.stderr[-2000:]}")
    return values


def our_values(exprs: list[str], prelude: str = "") -> list[str]:
    """What our interpreter prints for each of EXPRS (errors print as ERROR)."""
    program = LispProgram()
    if prelude:
        program.load_text(prelude, "prelude.lisp")
    run = program.interpreter(limits=Limits.within(120))
    out = []
    for text in exprs:
        (form,) = read_program(text, "expr.lisp").forms
        try:
            value = run.evaluate(form)
        except LispRuntimeError:
            out.append("ERROR")
            continue
        except LispError as e:  # a sandbox or fuel error is never an expected answer
            raise AssertionError(f"{text}: {e}") from e
        out.append(prin1_to_string(from_term(value)))
    return out


def compare(exprs: list[str], prelude: str = "") -> None:
    """Assert that both print the same for every expression (all mismatches listed)."""
    ours = our_values(exprs, prelude)
    theirs = sbcl_values(exprs, prelude)
    bad = [f"{e}\n    ours: {a}\n    sbcl: {b}" for e, a, b in zip(exprs, ours, theirs) if a != b]
    assert not bad, "\n".join(bad)
