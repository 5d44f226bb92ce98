;; A domain whose method finds its route with a companion file's function (graph-helpers.lisp,
;; loaded with --lisp), which reads the edges with SHOP2's query-current-state.
(defdomain graph-walk (
  (:operator (!move ?a ?b) ((at ?a)) ((at ?a)) ((at ?b)))
  (:method (go ?to)
    ((at ?from) (assign ?path (shortest-path '?from '?to)))
    ((walk ?path)))
  (:method (walk (?a ?b . ?rest))
    ()
    ((!move ?a ?b) (walk (?b . ?rest))))
  (:method (walk (?a))
    () ())))
