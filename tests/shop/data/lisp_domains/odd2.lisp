(defdomain odd2 (
  (:operator (!a) () () ())
  (:operator (!b) () () ())
  (:method (m) ((nope)) ((!a)) ())
  (:method (k) () ((!a)) (:first (nope)))))
(defproblem p1 odd2 () ((m) (!b)))
(defproblem p2 odd2 () ((k) (!b)))
