; A dotted operator head, and tasks with too few arguments for a dotted head.
(defdomain rest-few (
  (:operator (!op2 ?a . ?r) () () ((got ?a ?r)))
  (:operator (!chk ?a ?r) ((got ?a ?r)) () ())
  (:method (two ?a . ?rest) () ((!op2 ?a . ?rest) (!chk ?a ?rest)))
  (:method (two . ?any) () ((!op2 none)))))
(defproblem q3 rest-few () ((two a b c)))
(defproblem q0 rest-few () ((two)))
(defproblem qop0 rest-few () ((!op2)))
