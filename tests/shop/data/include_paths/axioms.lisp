(in-package :shop2-user)
(defdomain split-axioms
  ((:- (route ?a ?b) ((link ?a ?b)))))
