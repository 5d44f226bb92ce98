"""Variables that one task's reduction binds and later tasks use (issue 20).

Each case is a tiny domain over the operators below, a state and a task list;
the expected first plan (with ``!!`` operators) is what the real SHOP2 2.11
printed for it (the oracle, ``run-shop2.sh --full``); ``"error"`` means SHOP2
stopped with a Lisp error.  SHOP2 names the variables it makes when it
standardizes a method apart ``#:?NAME<counter>``; the counter is its own, so
such names are compared without it.  The oracle test re-checks every case
whenever SBCL is installed.
"""

from __future__ import annotations

OPERATORS = """
  (:operator (!choose ?x) ((candidate ?x)) () ())
  (:operator (!use ?x) () () ((used ?x)))
  (:operator (!noop ?x) () () ())
  (:operator (!look ?x) () () ())
"""

Expected = list[str] | str | None

# name: (methods and further operators, state, task list, SHOP2's first plan)
CASES: dict[str, tuple[str, str, str, Expected]] = {
    "issue_example": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) () ((!choose ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((fetch-and-use ?what))",
        ["(!CHOOSE BOX7)", "(!USE BOX7)"]),
    "two_levels_deep": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) () ((pick2 ?x)))
     (:method (pick2 ?y) () ((pick3 ?y)))
     (:method (pick3 ?z) () ((!choose ?z)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((fetch-and-use ?what))",
        ["(!CHOOSE BOX7)", "(!USE BOX7)"]),
    "assign_in_method": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) ((assign ?x (quote box9))) ((!noop ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "()", "((fetch-and-use ?what))",
        ["(!NOOP BOX9)", "(!USE BOX9)"]),
    "assign_in_operator": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) () ((!set ?x)))
     (:operator (!set ?v) ((assign ?v (+ 2 3))) () ())
     (:method (use ?x) () ((!use ?x)))""",
        "()", "((fetch-and-use ?what))",
        ["(!SET 5)", "(!USE 5)"]),
    "method_precondition": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) ((candidate ?x)) ((!noop ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7) (candidate box8))", "((fetch-and-use ?what))",
        ["(!NOOP BOX7)", "(!USE BOX7)"]),
    "method_precondition_backtracks": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) ((candidate ?x)) ((!noop ?x)))
     (:method (use ?x) ((good ?x)) ((!use ?x)))""",
        "((candidate box7) (candidate box8) (candidate box6) (good box8))", "((fetch-and-use ?what))",
        ["(!NOOP BOX8)", "(!USE BOX8)"]),
    "method_precondition_or": (
        """
     (:method (top ?x) () (:ordered (pick ?x) (!use ?x)))
     (:method (pick ?x) ((or (special ?x) (candidate ?x)) (not (bad ?x))) ((!noop ?x)))""",
        "((candidate box1) (candidate box2) (bad box2) (special box3))", "((top ?w))",
        ["(!NOOP BOX1)", "(!USE BOX1)"]),
    "first_in_method": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) (:first (candidate ?x)) ((!noop ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7) (candidate box8))", "((fetch-and-use ?what))",
        ["(!NOOP BOX8)", "(!USE BOX8)"]),
    "sort_by_in_method": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) (:sort-by ?n #'> (size ?x ?n)) ((!noop ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((size box7 3) (size box8 5))", "((fetch-and-use ?what))",
        ["(!NOOP BOX8)", "(!USE BOX8)"]),
    "axiom_binds": (
        """
     (:- (usable ?x) ((candidate ?x)))
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) ((usable ?x)) ((!noop ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((fetch-and-use ?what))",
        ["(!NOOP BOX7)", "(!USE BOX7)"]),
    "setof_binds": (
        """
     (:method (top ?s) () (:ordered (collect ?s) (!noop ?s)))
     (:method (collect ?out) ((setof ?c (candidate ?c) ?out)) ((!look ?out)))""",
        "((candidate box7) (candidate box8))", "((top ?s))",
        ["(!LOOK (BOX7 BOX8))", "(!NOOP (BOX7 BOX8))"]),
    "assign_star_alternatives": (
        """
     (:method (top ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick ?x) ((assign* ?x (quote (box1 box2 box3)))) ((!noop ?x)))
     (:method (use ?x) ((good ?x)) ((!use ?x)))""",
        "((good box2))", "((top ?w))",
        ["(!NOOP BOX2)", "(!USE BOX2)"]),
    "unordered": (
        """
     (:method (fetch-and-use ?x) () (:unordered (pick ?x) (use ?x)))
     (:method (pick ?x) () ((!choose ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((fetch-and-use ?what))",
        ["(!CHOOSE BOX7)", "(!USE BOX7)"]),
    "unordered_use_first_needs_binding": (
        """
     (:method (fetch-and-use ?x) () (:unordered (use ?x) (pick ?x)))
     (:method (pick ?x) () ((!choose ?x)))
     (:method (use ?x) ((candidate ?x)) ((!look ?x)))""",
        "((candidate box7) (candidate box8))", "((fetch-and-use ?what))",
        ["(!LOOK BOX7)", "(!CHOOSE BOX7)"]),
    "immediate": (
        """
     (:method (fetch-and-use ?x) () (:unordered (use ?x) (:immediate pick ?x)))
     (:method (pick ?x) () ((!choose ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((fetch-and-use ?what))",
        ["(!CHOOSE BOX7)", "(!USE BOX7)"]),
    "problem_task_list": (
        """
     (:method (pick ?x) () ((!choose ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((pick ?what) (use ?what) (!look ?what))",
        ["(!CHOOSE BOX7)", "(!USE BOX7)", "(!LOOK BOX7)"]),
    "problem_unordered": (
        """
     (:method (pick ?x) () ((!choose ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "(:unordered (pick ?what) (!look ?what))",
        ["(!CHOOSE BOX7)", "(!LOOK BOX7)"]),
    "problem_immediate": (
        """
     (:method (pick ?x) () ((!choose ?x)))""",
        "((candidate box7))", "(:unordered (!look ?what) (:immediate pick ?what))",
        ["(!CHOOSE BOX7)", "(!LOOK BOX7)"]),
    "unground_step_at_end": (
        """
     (:method (top ?x) () (:ordered (!noop ?x) (!look ?y)))""",
        "()", "((top ?what))",
        ["(!NOOP ?WHAT)", "(!LOOK #:?Y189)"]),
    "step_before_binding": (
        """
     (:method (top ?x) () (:ordered (!noop ?x) (!choose ?x) (!look ?x)))""",
        "((candidate box7))", "((top ?what))",
        ["(!NOOP ?WHAT)", "(!CHOOSE BOX7)", "(!LOOK BOX7)"]),
    "operator_sibling_in_parent": (
        """
     (:method (top ?x) () (:ordered (sub ?x) (!noop ?x)))
     (:method (sub ?x) () (:ordered (!look ?x) (!choose ?x)))""",
        "((candidate box7))", "((top ?w))",
        ["(!LOOK ?W)", "(!CHOOSE BOX7)", "(!NOOP BOX7)"]),
    "method_free_variable": (
        """
     (:method (top) () (:ordered (pick ?y) (use ?y)))
     (:method (pick ?x) () ((!choose ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((top))",
        ["(!CHOOSE BOX7)", "(!USE BOX7)"]),
    "head_constant_binds": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick box5) () ((!noop box5)))
     (:method (use ?x) () ((!use ?x)))""",
        "()", "((fetch-and-use ?what))",
        ["(!NOOP BOX5)", "(!USE BOX5)"]),
    "operator_head_constant_binds": (
        """
     (:method (fetch-and-use ?x) () (:ordered (!fix ?x) (use ?x)))
     (:operator (!fix box4) () () ())
     (:method (use ?x) () ((!use ?x)))""",
        "()", "((fetch-and-use ?what))",
        ["(!FIX BOX4)", "(!USE BOX4)"]),
    "head_structure_binds": (
        """
     (:method (fetch-and-use ?x) () (:ordered (pick ?x) (use ?x)))
     (:method (pick (pair ?a ?b)) ((candidate ?a)) ((!choose ?b)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((fetch-and-use ?what))",
        ["(!CHOOSE BOX7)", "(!USE (PAIR BOX7 BOX7))"]),
    "method_precondition_through_structure": (
        """
     (:method (top ?a ?b) () (:ordered (match (pair ?a ?b)) (!noop ?a) (!look ?b)))
     (:method (match ?p) ((rel ?p)) ())""",
        "((rel (pair box1 box2)))", "((top ?q ?r))",
        ["(!NOOP BOX1)", "(!LOOK BOX2)"]),
    "operator_precondition_through_structure": (
        """
     (:method (top ?a ?b) () (:ordered (!match (pair ?a ?b)) (!noop ?a) (!look ?b)))
     (:operator (!match ?p) ((rel ?p)) () ())""",
        "((rel (pair box1 box2)))", "((top ?q ?r))",
        ["(!MATCH (PAIR BOX1 BOX2))", "(!NOOP BOX1)", "(!LOOK BOX2)"]),
    "var_to_var_then_bound": (
        """
     (:method (top) () (:ordered (same ?a ?b) (!choose ?b) (!noop ?a)))
     (:method (same ?x ?x) () ())""",
        "((candidate box7))", "((top))",
        ["(!CHOOSE BOX7)", "(!NOOP BOX7)"]),
    "operator_axiom_binds": (
        """
     (:- (usable ?x) ((candidate ?x)))
     (:operator (!pick ?x) ((usable ?x)) () ())
     (:method (fetch-and-use ?x) () (:ordered (!pick ?x) (use ?x)))
     (:method (use ?x) () ((!use ?x)))""",
        "((candidate box7))", "((fetch-and-use ?what))",
        ["(!PICK BOX7)", "(!USE BOX7)"]),
    "call_after_binding": (
        """
     (:method (top ?n) () (:ordered (!set ?n) (next ?n)))
     (:method (next ?m) () ((!noop (call + ?m 1))))
     (:operator (!set ?v) ((assign ?v 41)) () ())""",
        "()", "((top ?k))",
        ["(!SET 41)", "(!NOOP 42)"]),
    "call_in_method_tail_sibling": (
        """
     (:method (top ?n) () (:ordered (!set ?n) (next (call + ?n 1))))
     (:method (next ?m) () ((!noop ?m)))
     (:operator (!set ?v) ((assign ?v 41)) () ())""",
        "()", "((top ?k))",
        "error"),
    "variable_a_precondition_leaves_unbound": (
        """
     (:operator (!op ?a ?b) () () ())
     (:method (top) () ((m a) (m ?w)))
     (:method (m ?x) ((setof ?y (q ?x ?y) ?s)) ((!op ?y ?s)))""",
        "((q a b) (q a c))", "((top))",
        ["(!OP #:?Y194 (B C))", "(!OP #:?Y223 (B C))"]),
}

# Every plan (``:which :all``), as SHOP2 2.11 returned them (checked once with
# FIND-PLANS in SBCL; the oracle script prints only the first plan).
ALL_PLANS: dict[str, list[list[str]]] = {
    "method_precondition": [["(!NOOP BOX7)", "(!USE BOX7)"], ["(!NOOP BOX8)", "(!USE BOX8)"]],
    "unordered_use_first_needs_binding": [["(!LOOK BOX7)", "(!CHOOSE BOX7)"], ["(!LOOK BOX8)", "(!CHOOSE BOX8)"],
                                          ["(!CHOOSE BOX8)", "(!LOOK BOX8)"]],
    "assign_star_alternatives": [["(!NOOP BOX2)", "(!USE BOX2)"]],
}


def domain_text(name: str) -> str:
    return f"(defdomain d ({OPERATORS}{CASES[name][0]}))"


def problem_text(name: str) -> str:
    _methods, state, tasks, _expected = CASES[name]
    return f"(defproblem p d {state} {tasks})"
