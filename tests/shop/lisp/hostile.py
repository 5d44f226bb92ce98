"""Hostile Lisp forms, by class: each must end at the deadline or the memory cap with a typed error.

Every form is something the sandbox admits (no I/O, no eval of data), so
only the fuel stops it.  ``DAG`` builds a list shared N levels deep with
``let``/``dotimes``/``setq``/``list`` (2**N leaves in 2*N conses); ``RING``
a circular list; ``KNOT`` a list that is its own car.  The classes are the
rows of docs/shop-lisp.md's table of hostile classes.
"""

from __future__ import annotations

from dataclasses import dataclass


def dag(name: str, levels: int = 40) -> str:
    return f"({name} (let ((x (list 1 2))) (dotimes (i {levels}) (setq x (list x x))) x))"


DAGS = "(defun dag (n) (let ((x (list 1 2))) (dotimes (i n) (setq x (list x x))) x))"
RINGS = ("(defun ring () (let ((l (list 1 2 3))) (setf (cdr (last l)) l) l))"
         " (defun knot () (let ((l (list 1 2))) (setf (car l) l) l))"
         " (defun vring () (let ((v (make-array 2))) (setf (aref v 0) v) v))")
PRELUDE = DAGS + " " + RINGS


LIMIT, REFUSED, ERROR, VALUE = "limit", "refused", "error", "value"


@dataclass(frozen=True)
class Hostile:
    """A form of class CLS, and how it must end: at a limit (time or memory: ``LispFuelError``),
    refused (``LispSandboxError``), with a Lisp error (``LispRuntimeError``: a stack too deep for
    a car-circular walk, a bad FORMAT parameter) or, for the few builtins bounded by design, a value."""

    cls: str
    text: str
    expect: str = LIMIT

    @property
    def id(self) -> str:
        return f"{self.cls}:{self.text[:60]}"


def _forms(cls: str, *texts: str | tuple[str, str]) -> list[Hostile]:
    return [Hostile(cls, t) if isinstance(t, str) else Hostile(cls, t[0], t[1]) for t in texts]


FORMS: list[Hostile] = [
    *_forms("shared-walk",
            "(equal (dag 40) (dag 40))",
            "(equalp (dag 40) (dag 40))",
            "(tree-equal (dag 40) (dag 40))",
            "(length (copy-tree (dag 40)))",
            "(subst 3 1 (dag 40))",
            "(sublis '((1 . 3)) (dag 40))",
            "(let ((h (make-hash-table :test 'equal))) (setf (gethash (dag 40) h) 1))",
            "(let ((h (make-hash-table :test 'equalp))) (gethash (dag 40) h))",
            "(count (dag 40) (list (dag 40) (dag 40)) :test #'equal)",
            "(remove-duplicates (list (dag 40) (dag 40)) :test #'equal)",
            "(member (dag 40) (list 1 (dag 40)) :test 'equal)",
            "(dag 40)"),
    *_forms("shared-print",
            "(prin1-to-string (dag 40))",
            "(princ-to-string (dag 40))",
            "(write-to-string (dag 40))",
            "(format nil \"~S\" (dag 40))",
            "(format nil \"~A\" (dag 40))",
            "(length (format nil \"~{~A~}\" (dag 30)))",
            "(with-output-to-string (s) (prin1 (dag 40) s))"),
    *_forms("circular",
            "(equal (ring) (ring))",
            "(equalp (ring) (ring))",
            "(tree-equal (ring) (ring))",
            ("(equal (knot) (knot))", ERROR),
            "(copy-tree (ring))",
            "(let ((h (make-hash-table :test 'equal))) (setf (gethash (ring) h) 1))",
            ("(prin1-to-string (ring))", REFUSED),
            ("(format nil \"~A\" (knot))", REFUSED),
            ("(prin1-to-string (vring))", REFUSED),
            "(ring)",
            ("(equalp (vring) (vring))", ERROR)),
    *_forms("big-integer",
            "(expt 10 100000000)",
            "(ash 1 10000000000)",
            "(let ((x 3)) (dotimes (i 40) (setq x (* x x))) x)",
            "(let ((l nil)) (dotimes (i 3000) (push (expt 7 150000) l)) (length l))",
            "(let ((l nil)) (dotimes (i 3000) (push (ash 1 500000) l)) (length l))",
            "(expt 3/2 100000000)",
            "(let ((x 1/3)) (dotimes (i 40) (setq x (+ x (/ 1 (1+ (denominator x)))))) x)",
            "(let ((x 2/3)) (dotimes (i 40) (setq x (* x x))) x)",
            "(apply #'lcm (loop for i from 1 below 100000 collect (+ (expt 2 61) i)))",
            # compiled +, -, 1+ and 1- of big integers: each sum is a new 62 KiB integer
            "(let ((x (ash 1 500000)) (l nil)) (dotimes (i 3000) (push (+ x i) l)) (length l))",
            "(let ((x (ash 1 500000)) (l nil)) (dotimes (i 3000) (push (- x i 1) l)) (length l))",
            "(let ((x (ash 1 500000)) (l nil)) (dotimes (i 3000) (push (1+ x) l)) (length l))",
            "(let ((x (ash 1 500000)) (l nil)) (dotimes (i 3000) (push (1- x) l)) (length l))",
            "(let ((x 1)) (dotimes (i 100000000) (setq x (+ x x))) x)"),
    *_forms("format-padding",
            "(format nil \"~100000000A\" 1)",
            "(format nil \"~v@A\" 100000000 1)",
            "(format nil \"~1000000000,,,'xA\" 1)",
            "(format nil \"~v,'0D\" 100000000 1)",
            "(format nil \"~v%\" 100000000)",
            "(format nil \"~v~\" 100000000)",
            "(format nil \"~vT\" 100000000)",
            "(format nil \"~v,2F\" 100000000 1.5)",
            "(format nil \"~,100000000F\" 1.5)",
            "(let ((s \"ab\")) (dotimes (i 40) (setq s (format nil \"~A~vA\" s (length s) s))) (length s))",
            "(format nil \"~{~}\" \"x\" '(1))",
            ("(format nil \"~@{~:*~}\" 1)", ERROR),
            "(format nil \"~36R\" (expt 7 180000))",
            ("(format nil \"~1R\" 5)", ERROR)),
    *_forms("sequences",
            "(let ((s \"ab\")) (dotimes (i 40) (setq s (concatenate 'string s s))) (length s))",
            "(let ((l (list 1))) (dotimes (i 40) (setq l (append l l))) (length l))",
            "(let ((s \"ab\")) (dotimes (i 40) (setq s (format nil \"~A~A\" s s))) (length s))",
            "(let ((s \"ab\")) (dotimes (i 40) (setq s (string-upcase (concatenate 'string s s)))) s)",
            "(with-output-to-string (o) (loop (write-string \"xxxxxxxxxxxxxxxx\" o)))",
            "(let ((o (make-string-output-stream))) (loop (princ 12345678901234567890 o)))",
            "(make-string 1000000000)",
            "(make-array 1000000000)",
            "(make-list 100000000)",
            "(make-hash-table :size 1000000000)",
            "(let ((h (make-hash-table))) (dotimes (i 100000000) (setf (gethash i h) i)))",
            "(let ((v (make-array 0 :adjustable t :fill-pointer 0))) (loop (vector-push-extend 1 v)))",
            "(let ((l nil)) (loop (push (make-symbol \"xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx\") l)))",
            "(let ((l nil)) (loop (push (gensym) l)))",
            "(let ((s (make-string 10000000 :initial-element #\\a))) (dotimes (i 100) (setq s (reverse s))) 1)",
            "(prin1-to-string (coerce (dag 40) 'vector))",
            "(let ((s (make-string 100000 :initial-element #\\a)) (l nil)) (loop (push (string-upcase s) l)))",
            "(let ((l nil)) (loop (push (copy-seq \"xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx\") l)))",
            "(let ((s (make-string 1000000 :initial-element #\\a)) (l nil)) (loop (push (subseq s 1) l)))",
            "(let ((l nil)) (loop (push (prin1-to-string 123456789012345678901234567890) l)))",
            "(length (remove-duplicates (loop for i below 200000 collect i) :test #'equal))",
            "(length (union (loop for i below 200000 collect i) (loop for i below 200000 collect (- i))))",
            # 4e8 comparisons (about a minute unpolled), from lists small enough to build well within the deadline
            "(search (append (make-list 20000 :initial-element 1) (list 2)) (make-list 40000 :initial-element 1))",
            "(length (sort (loop for i below 400000 collect (mod (* i 7919) 400000)) #'<))",
            "(length (stable-sort (loop for i below 400000 collect (mod (* i 7919) 400000)) #'<))",
            ("(sxhash (dag 40))", VALUE),
            ("(sxhash (ring))", VALUE)),
]
"""At least 40 forms; every one must be bounded."""
