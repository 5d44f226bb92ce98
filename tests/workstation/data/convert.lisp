;;; Plans with every kind of term a plan can hold: whole and fractional costs,
;;; floats, strings, NIL and numbers in steps. The workers send the simple ones
;;; as JSON and these in SHOP2's printed form; the in-process path must give
;;; the same answer for both (test_workstation_inline.py).
(defdomain convert
  ((:operator (!weigh ?x 2.5) () () ((weighed ?x)) 0.5)
   (:operator (!label ?x "fragile") () () ((labelled ?x)) 2)
   (:operator (!tag ?x nil 7) () () ((tagged ?x)))
   (:operator (!plain ?x) () () ((done ?x)))
   (:method (handle ?x) () ((!weigh ?x 2.5) (!label ?x "fragile") (!tag ?x nil 7) (!plain ?x)))
   (:method (simple ?x) () ((!plain ?x)))))
