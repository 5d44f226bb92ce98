(defdomain part (
  (:operator (!from-part ?x) () () ())))
