;;; Problems for the embedded backend's in-process path (see test_workstation_inline.py).
;;; walk: one step per (next ?x ?y) fact; a long chain outgrows any small budget.
;;; ponder: one precondition whose proof tries every combination of six items
;;;   before it fails, with no node expansion in between (only the prover's
;;;   own time check can notice a deadline); 10^6 combinations.
;;; ponder-long: the same over seven items, 10^7 combinations (seconds).
;;; ponder-huge: the same over eight items, 10^8 combinations (a minute and more).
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
   (:method (ponder-long)
            ((item ?a) (item ?b) (item ?c) (item ?d) (item ?e) (item ?f) (item ?g) (never)) ((!noop))
            () ((!noop)))
   (:method (ponder-huge)
            ((item ?a) (item ?b) (item ?c) (item ?d) (item ?e) (item ?f) (item ?g) (item ?h) (never)) ((!noop))
            () ((!noop)))
   (:- (reach ?x ?z) ((next ?x ?z)) ((next ?x ?y) (reach ?y ?z)))
   (:method (check-reach ?x ?z)
            ((reach ?x ?z)) ((!noop)))))
