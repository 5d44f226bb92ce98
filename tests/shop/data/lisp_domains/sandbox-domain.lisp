(defdomain sandboxed (
  (:operator (!done) () () ())
  (:method (go) ((eval (save 1))) ((!done)))))
(defproblem p sandboxed () ((go)))
