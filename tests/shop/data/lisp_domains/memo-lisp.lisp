;; An axiom whose proof runs Lisp with a side effect is proved every time it is asked,
;; even for the same goal in the same state.
(in-package :shop2-user)
(defparameter *ticks* 0)
(defdomain memolisp
  ((:operator (!report ?n) () () ())
   (:- (tick) ((eval (progn (setf *ticks* (+ *ticks* 1)) t))))
   (:- (counted ?n) ((tick) (assign ?n *ticks*)))
   (:method (twice) () ((check) (check) (done)))
   (:method (check) ((tick)) ())
   (:method (done) ((counted ?n)) ((!report ?n)))))
(defproblem p memolisp () ((twice)))
