"""Regenerate shop2-stdout/*.out by running the real SHOP2 2.11 under SBCL.

    python tests/workstation/data/regenerate_shop2_samples.py

Uses the workstation's own compiled SHOP2 core (workstation.sbcl_image).
The samples are facts about SHOP2's output, kept so the parser tests run
without SBCL.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

from workstation.sbcl_image import prepare_image  # noqa: E402

BLOCKS = HERE.parents[3] / "shared" / "third_party" / "shop2" / "examples" / "blocks"

SAMPLES: dict[str, list[str]] = {
    "forklift-plans.out": [f'(load "{HERE}/forklift.lisp")', f'(load "{HERE}/forklift-problem.lisp")',
                           "(find-plans 'example :verbose :plans)"],
    "forklift-long-plans.out": [f'(load "{HERE}/forklift.lisp")', f'(load "{HERE}/forklift-problem.lisp")',
                                "(find-plans 'example :verbose :long-plans)"],
    "choices-all-plans.out": [f'(load "{HERE}/choices.lisp")', "(find-plans 'three :which :all :verbose :plans)"],
    "choices-all-long-plans.out": [f'(load "{HERE}/choices.lisp")',
                                   "(find-plans 'three :which :all :verbose :long-plans)"],
    "choices-no-plan.out": [f'(load "{HERE}/choices.lisp")', "(find-plans 'none :verbose :plans)"],
    "two-problems.out": [f'(load "{HERE}/choices.lisp")', "(find-plans 'three :verbose :plans)",
                         "(find-plans 'none :verbose :long-plans)"],
    "blocks100-plans.out": [f'(load "{BLOCKS}/block2.lisp")', "(define-blocks-domain)",
                            f'(load "{BLOCKS}/problem100.lisp")', "(find-plans 'bw_ran_100_1 :verbose :plans)"],
}


def main() -> int:
    image = prepare_image()
    for name, forms in SAMPLES.items():
        argv = [image.sbcl, "--core", str(image.core), "--noinform", "--control-stack-size", "256MB",
                "--end-runtime-options", "--no-sysinit", "--no-userinit", "--disable-debugger", "--non-interactive",
                "--eval", "(in-package :shop2-user)"]
        for form in forms:
            argv += ["--eval", form]
        result = subprocess.run(argv, capture_output=True, text=True, timeout=600, check=True)
        (HERE / "shop2-stdout" / name).write_text(result.stdout)
        print(f"wrote {name} ({len(result.stdout)} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
