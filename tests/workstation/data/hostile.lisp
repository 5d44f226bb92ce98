;;; Lisp that runs for seconds inside one builtin call: (spin N) builds two
;;; lists of N levels, each level two references to the one below, and
;;; compares them, so `equal` walks 2^N paths before it answers.
(defdomain hostile
  ((:operator (!done ?r) () () ())
   (:method (spin ?n)
            ((assign ?r (let ((a (list 1)) (b (list 1)))
                          (dotimes (i ?n) (setq a (list a a)) (setq b (list b b)))
                          (equal a b))))
            ((!done ?r)))))
