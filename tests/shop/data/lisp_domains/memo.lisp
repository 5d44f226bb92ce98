;; The same axiom goals asked before and after operators change the facts they read:
;; the answers must follow the state (a ground goal, and a goal with variables asked
;; for all its satisfiers), however the planner keeps them between proofs.
(in-package :shop2-user)
(defdomain memo
  ((:operator (!open ?d) ((closed ?d)) ((closed ?d)) ((open ?d)))
   (:operator (!walk ?d) () () ((walked ?d)))
   (:operator (!pick ?x) () () ())
   (:- (passable ?d) ((open ?d)))
   (:- (reachable ?x) ((open ?d) (behind ?x ?d)))
   (:method (go ?d)
     yes ((passable ?d)) ((!walk ?d))
     no ((not (passable ?d))) ((!open ?d) (go ?d)))
   (:method (fetch-first)
     some ((reachable ?x)) ((!pick ?x))
     none () ())
   (:method (fetch)
     ((reachable ?x)) ((!pick ?x)))
   (:method (all)
     () ((fetch-first) (go d1) (fetch) (go d2) (fetch)))))
(defproblem p memo
  ((closed d1) (closed d2) (behind box1 d1) (behind box2 d2))
  ((all)))
