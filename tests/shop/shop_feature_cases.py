"""Tiny hand-built domains, one per feature; expected plans checked against SHOP2.

Each case was run through the real SHOP2 2.11 (the oracle); the oracle test
re-checks them whenever SBCL is installed.
"""

from __future__ import annotations

CASES: dict[str, tuple[str, str, list[str]]] = {
    'if_then_else_branches': (
        '\n(defdomain d (\n  (:operator (!a ?x) () () ())\n  (:operator (!never) ((impossible)) () ())\n  (:method (top) first-branch ((p ?x)) ((!a ?x) (!never)) second-branch () ((!a second)))\n  (:method (top) () ((!a other-method)))))',
        '(defproblem p d ((p one)) ((top)))',
        ['(!A OTHER-METHOD)']),
    'operator_takes_first_satisfier': (
        '\n(defdomain d ((:operator (!use ?x) ((p ?x)) () ())))',
        '(defproblem p d ((p a) (p b) (p c)) ((!use ?y)))',
        ['(!USE C)']),
    'method_satisfier_order': (
        '\n(defdomain d ((:operator (!use ?x) () () ())\n  (:operator (!only-b ?x) ((q ?x)) () ())\n  (:method (m) ((p ?x)) ((!use ?x) (!only-b ?x)))))',
        '(defproblem p d ((p a) (q b) (p b) (p c) (q c)) ((m)))',
        ['(!USE B)', '(!ONLY-B B)']),
    'state_order_after_backtracking': (
        '\n(defdomain d (\n  (:operator (!del ?x) ((p ?x)) ((p ?x)) ())\n  (:operator (!never) ((impossible)) () ())\n  (:operator (!pick ?x) ((p ?x)) () ())\n  (:method (top) () ((!del b) (!never)))\n  (:method (top) () ((!pick ?x)))))',
        '(defproblem p d ((p a) (p b) (p c)) ((top)))',
        ['(!PICK B)']),
    'axioms_recursive_and_ordered': (
        '\n(defdomain d (\n  (:- (above ?x ?y) ((on ?x ?y)) ((on ?x ?z) (above ?z ?y)))\n  (:operator (!use ?x) () () ())\n  (:method (m) ((above ?x c)) ((!use ?x)))))',
        '(defproblem p d ((on a b) (on b c) (on d a)) ((m)))',
        ['(!USE B)']),
    'logical_connectives': (
        '\n(defdomain d (\n  (:operator (!use ?x ?y ?z) () () ())\n  (:method (m)\n    (and (or (p ?x) (q ?x)) (not (r ?x))\n         (imply (s ?x) (t ?x))\n         (forall (?w) (p ?w) (u ?w))\n         (exists (?v) (q ?v) (u ?v))\n         (p ?y) (not (= ?x ?y)) (q ?z))\n    ((!use ?x ?y ?z)))\n  (:- (= ?a ?a) ())))',
        '(defproblem p d ((p a) (p b) (q c) (r a) (u a) (u b) (u c) (s b) (t b)) ((m)))',
        ['(!USE B A C)']),
    'call_eval_assign': (
        '\n(defdomain d (\n  (:operator (!use ?x) () () ())\n  (:method (m) ((n ?x) (eval (> ?x 1)) (call < ?x 10) (assign ?y (call + ?x (* 2 ?x))) (assign ?z (/ ?x 4)))\n           ((!use ?y) (!use ?z) (!use (call float ?z))))))',
        '(defproblem p d ((n 1) (n 3) (n 12)) ((m)))',
        ['(!USE 9)', '(!USE 3/4)', '(!USE 0.75)']),
    'setof_bagof': (
        '\n(defdomain d (\n  (:operator (!use ?x) () () ())\n  (:method (m) ((setof ?x (p ?x ?y) ?set) (bagof ?x (p ?x ?y) ?bag)) ((!use ?set) (!use ?bag)))))',
        '(defproblem p d ((p a 1) (p b 1) (p a 2)) ((m)))',
        ['(!USE (B A))', '(!USE (A B A))']),
    'first_and_sort_by': (
        "\n(defdomain d (\n  (:operator (!use ?x) () () ())\n  (:method (m) (:first (n ?x)) ((!use ?x) (up) (down)))\n  (:method (up) (:sort-by ?x (n ?x)) ((!use ?x)))\n  (:method (down) (:sort-by ?x #'> (n ?x)) ((!use ?x)))))",
        '(defproblem p d ((n 2) (n 3) (n 1)) ((m)))',
        ['(!USE 1)', '(!USE 1)', '(!USE 3)']),
    'unordered_and_immediate': (
        '\n(defdomain d (\n  (:operator (!a) () () ((did-a)))\n  (:operator (!b) ((did-a)) () ())\n  (:operator (!c) () () ())\n  (:method (pair) () (:unordered (!b) (!a)))\n  (:method (top) () (:unordered (pair) (:task :immediate !c)))))',
        '(defproblem p d () ((top)))',
        ['(!C)', '(!A)', '(!B)']),
    'internal_operators': (
        '\n(defdomain d (\n  (:operator (!!note ?x) () () ((noted ?x)) 0)\n  (:operator (!go ?x) ((noted ?x)) () ())\n  (:method (m ?x) () ((!!note ?x) (!go ?x)))))',
        '(defproblem p d () ((m here)))',
        ['(!!NOTE HERE)', '(!GO HERE)']),
    'protection': (
        '\n(defdomain d (\n  (:operator (!guard) () () ((:protection (safe))))\n  (:operator (!break) () ((safe)) ())\n  (:operator (!careful) () () ())\n  (:method (m) () ((!guard) (act)))\n  (:method (act) () ((!break)))\n  (:method (act) () ((!careful)))))',
        '(defproblem p d ((safe)) ((m)))',
        ['(!GUARD)', '(!CAREFUL)']),
    'costs_and_alternatives': (
        '\n(defdomain d (\n  (:operator (!expensive) () () () 10)\n  (:operator (!cheap) () () () (* 2 .5))\n  (:method (m) () ((!expensive)))\n  (:method (m) () ((!cheap) (!cheap)))))',
        '(defproblem p d () ((m)))',
        ['(!EXPENSIVE)']),
}
