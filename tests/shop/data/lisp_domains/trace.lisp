;; SHOP2's debugging printers and format t write to the trace (stderr), never into the plan.
(defdomain traced (
  (:operator (!step ?x) ((at ?x)) () ((done ?x)))
  (:method (go ?x)
    ((eval (print-current-state)) (eval (progn (format t "going to ~a~%" '?x) t)))
    ((!step ?x) (report)))
  (:method (report)
    ((eval (shop2::print-current-plan)))
    ())))
(defproblem p traced ((at home)) ((go home)))
