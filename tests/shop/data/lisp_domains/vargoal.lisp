(defdomain vargoal (
  (:operator (!one ?a) () () ())
  (:- (all-true nil) ())
  (:- (all-true (?g . ?rest)) (and ?g (all-true ?rest)))
  (:method (check ?a ?b) ((all-true ((have ?a) (have ?b)))) ((!one ok)))
  (:method (check ?a ?b) () ((!one no)))))
(defproblem p1 vargoal ((have a) (have b)) ((check a b)))
(defproblem p2 vargoal ((have a)) ((check a b)))
(defproblem p3 vargoal ((have a)) (check a a))
