(defdomain odd (
  (:operator (!a) () () ())
  (:operator (!b) () () ())
  (:method (m) ((nope)) ((!a)) ((!b)))
  (:method (n) () ((!a)) named-branch)))
(defproblem p1 odd () ((m)))
(defproblem p2 odd () ((n)))
