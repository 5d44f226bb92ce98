;;; Problems for the embedded backend's in-process path (see test_workstation_inline.py).
;;; walk: one step per (next ?x ?y) fact; a long chain outgrows any small budget.
;;; ponder: one precondition whose proof tries every combination of six items
;;;   before it fails, with no node expansion in between (nothing for the
;;;   planner's own time check to notice); 10^6 combinations.
;;; reach: an axiom that calls itself once per chain link: a deep proof.
(defdomain inline
  ((:operator (!step ?x ?y) () () ((visited ?y)))
   (:operator (!noop) () () ())
   (:method (walk ?x)
            ((next ?x ?y)) ((!step ?x ?y) (walk ?y))
            () ())
   (:method (ponder)
            ((item ?a) (item ?b) (item ?c) (item ?d) (item ?e) (item ?f) (never)) ((!noop))
            () ((!noop)))
   (:- (reach ?x ?z) ((next ?x ?z)) ((next ?x ?y) (reach ?y ?z)))
   (:method (check-reach ?x ?z)
            ((reach ?x ?z)) ((!noop)))))
