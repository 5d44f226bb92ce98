;;; A method that never gets anywhere: walk forever between two rooms.
(defdomain endless (
  (:operator (!step ?from ?to) ((at ?from)) ((at ?from)) ((at ?to)))
  (:method (wander)
    a-to-b ((at a)) ((!step a b) (wander))
    b-to-a ((at b)) ((!step b a) (wander)))))

(defproblem forever endless ((at a)) ((wander)))
