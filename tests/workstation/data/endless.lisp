;;; A search that never ends in reasonable time: each (choose) may pick any of
;;; ten items and the last step can never apply, so the planner backtracks
;;; through 10^20 combinations. Plain SHOP2 language: every backend runs it.
(defdomain endless
  ((:operator (!pick ?x) ((item ?x)) () ((picked ?x)))
   (:operator (!finish) ((impossible)) () ())
   (:method (choose) ((item ?x)) ((!pick ?x)))
   (:method (search-forever)
            ()
            ((choose) (choose) (choose) (choose) (choose) (choose) (choose) (choose) (choose) (choose)
             (choose) (choose) (choose) (choose) (choose) (choose) (choose) (choose) (choose) (choose)
             (!finish)))))
