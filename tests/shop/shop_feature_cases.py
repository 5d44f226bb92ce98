"""Tiny hand-built domains, one per feature; expected plans checked against SHOP2.

Each case was run through the real SHOP2 2.11 (the oracle); the oracle test
re-checks them whenever SBCL is installed.
"""

from __future__ import annotations

CASES: dict[str, tuple[str, str, list[str]]] = {
    "if_then_else_branches": (
        """
(defdomain d (
  (:operator (!a ?x) () () ())
  (:operator (!never) ((impossible)) () ())
  (:method (top) first-branch ((p ?x)) ((!a ?x) (!never)) second-branch () ((!a second)))
  (:method (top) () ((!a other-method)))))""",
        "(defproblem p d ((p one)) ((top)))",
        ["(!A OTHER-METHOD)"]),
    "operator_takes_first_satisfier": (
        """
(defdomain d ((:operator (!use ?x) ((p ?x)) () ())))""",
        "(defproblem p d ((p a) (p b) (p c)) ((!use ?y)))",
        ["(!USE C)"]),
    "method_satisfier_order": (
        """
(defdomain d ((:operator (!use ?x) () () ())
  (:operator (!only-b ?x) ((q ?x)) () ())
  (:method (m) ((p ?x)) ((!use ?x) (!only-b ?x)))))""",
        "(defproblem p d ((p a) (q b) (p b) (p c) (q c)) ((m)))",
        ["(!USE B)", "(!ONLY-B B)"]),
    "state_order_after_backtracking": (
        """
(defdomain d (
  (:operator (!del ?x) ((p ?x)) ((p ?x)) ())
  (:operator (!never) ((impossible)) () ())
  (:operator (!pick ?x) ((p ?x)) () ())
  (:method (top) () ((!del b) (!never)))
  (:method (top) () ((!pick ?x)))))""",
        "(defproblem p d ((p a) (p b) (p c)) ((top)))",
        ["(!PICK B)"]),
    "axioms_recursive_and_ordered": (
        """
(defdomain d (
  (:- (above ?x ?y) ((on ?x ?y)) ((on ?x ?z) (above ?z ?y)))
  (:operator (!use ?x) () () ())
  (:method (m) ((above ?x c)) ((!use ?x)))))""",
        "(defproblem p d ((on a b) (on b c) (on d a)) ((m)))",
        ["(!USE B)"]),
    "logical_connectives": (
        """
(defdomain d (
  (:operator (!use ?x ?y ?z) () () ())
  (:method (m)
    (and (or (p ?x) (q ?x)) (not (r ?x))
         (imply (s ?x) (t ?x))
         (forall (?w) (p ?w) (u ?w))
         (exists (?v) (q ?v) (u ?v))
         (p ?y) (not (= ?x ?y)) (q ?z))
    ((!use ?x ?y ?z)))
  (:- (= ?a ?a) ())))""",
        "(defproblem p d ((p a) (p b) (q c) (r a) (u a) (u b) (u c) (s b) (t b)) ((m)))",
        ["(!USE B A C)"]),
    "call_eval_assign": (
        """
(defdomain d (
  (:operator (!use ?x) () () ())
  (:method (m) ((n ?x) (eval (> ?x 1)) (call < ?x 10) (assign ?y (call + ?x (* 2 ?x))) (assign ?z (/ ?x 4)))
           ((!use ?y) (!use ?z) (!use (call float ?z))))))""",
        "(defproblem p d ((n 1) (n 3) (n 12)) ((m)))",
        ["(!USE 9)", "(!USE 3/4)", "(!USE 0.75)"]),
    "setof_bagof": (
        """
(defdomain d (
  (:operator (!use ?x) () () ())
  (:method (m) ((setof ?x (p ?x ?y) ?set) (bagof ?x (p ?x ?y) ?bag)) ((!use ?set) (!use ?bag)))))""",
        "(defproblem p d ((p a 1) (p b 1) (p a 2)) ((m)))",
        ["(!USE (B A))", "(!USE (A B A))"]),
    'first_and_sort_by': (
        """
(defdomain d (
  (:operator (!use ?x) () () ())
  (:method (m) (:first (n ?x)) ((!use ?x) (up) (down)))
  (:method (up) (:sort-by ?x (n ?x)) ((!use ?x)))
  (:method (down) (:sort-by ?x #'> (n ?x)) ((!use ?x)))))""",
        '(defproblem p d ((n 2) (n 3) (n 1)) ((m)))',
        ['(!USE 1)', '(!USE 1)', '(!USE 3)']),
    "unordered_and_immediate": (
        """
(defdomain d (
  (:operator (!a) () () ((did-a)))
  (:operator (!b) ((did-a)) () ())
  (:operator (!c) () () ())
  (:method (pair) () (:unordered (!b) (!a)))
  (:method (top) () (:unordered (pair) (:task :immediate !c)))))""",
        "(defproblem p d () ((top)))",
        ["(!C)", "(!A)", "(!B)"]),
    "internal_operators": (
        """
(defdomain d (
  (:operator (!!note ?x) () () ((noted ?x)) 0)
  (:operator (!go ?x) ((noted ?x)) () ())
  (:method (m ?x) () ((!!note ?x) (!go ?x)))))""",
        "(defproblem p d () ((m here)))",
        ["(!!NOTE HERE)", "(!GO HERE)"]),
    "protection": (
        """
(defdomain d (
  (:operator (!guard) () () ((:protection (safe))))
  (:operator (!break) () ((safe)) ())
  (:operator (!careful) () () ())
  (:method (m) () ((!guard) (act)))
  (:method (act) () ((!break)))
  (:method (act) () ((!careful)))))""",
        "(defproblem p d ((safe)) ((m)))",
        ["(!GUARD)", "(!CAREFUL)"]),
    "costs_and_alternatives": (
        """
(defdomain d (
  (:operator (!expensive) () () () 10)
  (:operator (!cheap) () () () (* 2 .5))
  (:method (m) () ((!expensive)))
  (:method (m) () ((!cheap) (!cheap)))))""",
        "(defproblem p d () ((m)))",
        ["(!EXPENSIVE)"]),
}
