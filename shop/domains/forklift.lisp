;;; The forklift domain of the paper (Fig. 6), corrected so that SHOP2 accepts it:
;;; operators are !move, !pickup and !putdown; unload and load each have two
;;; branches (the robot is already where the block is, or it first goes there).
(defdomain forklift (
  (:operator (!move ?robot ?from ?to)
    ((at ?robot ?from))
    ((at ?robot ?from))
    ((at ?robot ?to)))

  (:operator (!pickup ?robot ?block)
    ((at ?robot ?shelf) (holding ?robot nothing) (blockloc ?block ?shelf))
    ((holding ?robot nothing) (blockloc ?block ?shelf))
    ((holding ?robot ?block) (free ?shelf)))

  (:operator (!putdown ?robot ?block ?shelf)
    ((at ?robot ?shelf) (holding ?robot ?block) (free ?shelf))
    ((holding ?robot ?block) (free ?shelf))
    ((holding ?robot nothing) (blockloc ?block ?shelf)))

  (:method (unload ?robot ?block ?shelf)
    already-there
    ((blockloc ?block ?n) (at ?robot ?n))
    ((!pickup ?robot ?block)
     (goto ?robot ?shelf)
     (!putdown ?robot ?block ?shelf))
    go-there-first
    ((blockloc ?block ?n) (not (at ?robot ?n)))
    ((goto ?robot ?n)
     (!pickup ?robot ?block)
     (goto ?robot ?shelf)
     (!putdown ?robot ?block ?shelf)))

  (:method (load ?robot ?block ?ramp)
    already-there
    ((blockloc ?block ?n) (at ?robot ?n))
    ((!pickup ?robot ?block)
     (!move ?robot ?n ?ramp)
     (!putdown ?robot ?block ?ramp))
    go-there-first
    ((blockloc ?block ?n) (not (at ?robot ?n)))
    ((goto ?robot ?n)
     (!pickup ?robot ?block)
     (!move ?robot ?n ?ramp)
     (!putdown ?robot ?block ?ramp)))

  (:method (goto ?robot ?destination)
    ((at ?robot ?loc))
    ((!move ?robot ?loc ?destination)))))
