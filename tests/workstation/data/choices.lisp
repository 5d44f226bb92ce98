(defdomain choices
  ((:operator (!go ?x) () () ((went ?x)))
   (:method (visit-one) ((place ?x)) ((!go ?x)))))
(defproblem three choices ((place alpha) (place beta) (place gamma)) ((visit-one)))
(defproblem none choices () ((visit-one)))
