(defdomain (inc :type domain) (
  (:include part "include-part.lisp")
  (:operator (!own ?x) () () ())
  (:method (go ?x) () ((!own ?x) (!from-part ?x)))))
(defproblem p inc () ((go a)))
