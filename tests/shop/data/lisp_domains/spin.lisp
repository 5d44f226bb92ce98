;; A precondition that never returns: the planner's time limit ends it.
(defun spin () (loop))
(defdomain spin (
  (:operator (!never) () () ())
  (:method (go) ((eval (spin))) ((!never)))))
(defproblem p spin () ((go)))
