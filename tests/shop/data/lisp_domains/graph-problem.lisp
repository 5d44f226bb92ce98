(defproblem p1 graph
  ((at n0) (edge n0 n1) (edge n1 n2) (edge n0 n3) (edge n3 n4) (edge n2 n5) (edge n4 n5) (edge n5 n6))
  ((go n5) (report)))
(defproblem p2 graph
  ((at n0) (edge n0 n1) (edge n1 n2) (edge n2 n5) (edge n5 n6))
  ((go n6)))
