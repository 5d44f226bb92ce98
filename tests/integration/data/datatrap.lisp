;;; A small domain of our own with every route by which SHOP2 evaluates or
;;; interprets a bound value: call, assign, eval, :sort-by keys, an operator's
;;; cost and a forall condition in an add list, each over a value a request
;;; supplies (tests/integration/test_security_data.py).  The arguments below are
;;; declared structured, so a list there reaches SHOP2 quoted; every other
;;; argument takes symbols and numbers only.
;;;
;;; structured-arguments: (held 1) (score 2) (use-call 1) (use-eval 1) (use-cost 1) (use-forall 1)
;;; pattern-arguments: (use-pattern 1) (probe 1)
(defdomain datatrap (
  (:operator (!note ?x) () () ((noted ?x)))
  (:operator (!pay ?x) () () ((paid)) ?x)
  (:operator (!mark-all ?condition) () () ((forall (?z) ?condition ((marked ?z)))))

  (:method (use-call ?x) ((assign ?y (call + ?x 1))) ((!note ?y)))
  (:method (use-eval ?x) ((eval ?x)) ((!note evaluated)))
  (:method (use-cost ?x) () ((!pay ?x)))
  (:method (use-forall ?condition) () ((!mark-all ?condition)))
  (:method (use-fact) ((held ?x) (assign ?y (call + ?x 1))) ((!note ?y)))
  (:method (use-sort) (:sort-by ?k ((score ?item ?k))) ((!note ?item)))
  (:method (use-atom ?x) ((assign ?y (call + ?x 1))) ((!note ?y)))
  ;; A pattern argument is taken apart by unification, as SHOP2's depots example does with its goals.
  (:method (use-pattern (?first . ?rest)) () ((!note ?first)))
  (:method (probe ?x) ((assign ?y (call identity ?x))) ((!note done)))))
