;;; An :include whose path is computed at read time (issue 28, item 3), as SHOP2's partitioned UMT2 test domain does.
(in-package :shop2-user)
(defdomain split
  ((:method (deliver ?p) ((at ?p ?from) (route ?from ?to)) ((!drive ?from ?to) (!drop ?p ?to)))
   (:include split-axioms #.(merge-pathnames "axioms.lisp" (or *compile-file-truename* *load-truename*)))
   (:include split-operators #.(merge-pathnames "parts/operators" (or *compile-file-truename* *load-truename*)))))
