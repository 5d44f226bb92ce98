(in-package :shop2-user)
(defdomain split-operators
  ((:operator (!drive ?a ?b) () () ((was-at ?a)))
   (:operator (!drop ?p ?at) ((at ?p ?from)) ((at ?p ?from)) ((at ?p ?at)))))
