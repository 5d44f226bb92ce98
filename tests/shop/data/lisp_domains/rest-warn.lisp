; Calls that can never fit a head, rest variable or not: warnings, positioned.
(defdomain warn (
  (:operator (!op2 ?a ?b . ?r) () () ())
  (:operator (!one ?a) () () ())
  (:method (m . ?x) () ((!op2 a) (!one a b . ?x) (!op2 a . ?x) (!one . ?x) (nothere . ?x)))))
(defproblem p warn () ((m)))
