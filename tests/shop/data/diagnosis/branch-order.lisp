;;; A method whose branches are in the wrong order: the first branch's
;;; precondition is too weak, so it is chosen for a locked door, and SHOP2
;;; never tries the second branch (a method's branches are if-then-else).
(defdomain doors (
  (:operator (!open ?door) ((closed ?door)) ((closed ?door)) ((open ?door)))
  (:operator (!unlock ?door) ((locked ?door) (have-key)) ((locked ?door)) ((closed ?door)))
  (:operator (!walk-through ?door) ((open ?door)) () ((inside)))

  (:method (enter ?door)
    just-open
    ((door ?door))
    ((!open ?door) (!walk-through ?door))
    unlock-first
    ((door ?door) (locked ?door))
    ((!unlock ?door) (!open ?door) (!walk-through ?door)))))

(defproblem locked-door doors
  ((door front) (locked front) (have-key))
  ((enter front)))
