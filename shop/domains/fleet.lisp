;;; A fleet of forklifts in one warehouse (docs/fleet.md).  The operators are
;;; the forklift domain's; the truck and the fleet's bookkeeping are internal
;;; (!!) operators, which plans leave out.
;;;
;;; Individual planning: (deliver ROBOT BLOCK PLACE HOME) takes one box from
;;; wherever it is to PLACE, and the robot home.
;;;
;;; Joint planning: (deliver-all) takes every box on the ramp, and every box
;;; the truck brings after it, in the order they arrive; each goes to the free
;;; shelf place, with the robot, that makes that robot's day end earliest
;;; (list scheduling; every tie broken by rank numbers, so the plan does not
;;; depend on the order of the facts).  The state says:
;;;   (home ROBOT NODE) (busy ROBOT 0) (rank ROBOT K)      for each robot, at home
;;;   (ramp NODE)                                          each ramp place
;;;   (shelf NODE) (rank NODE K)                           each shelf place
;;;   (arrival BLOCK K)                                    the truck's order
;;;   (behind NEXT BLOCK)       NEXT arrives where BLOCK was, once BLOCK is taken
;;;   (dist FROM TO DECIMETRES)                            track distances
;;; Every argument is a symbol or a number: busy, arrival and dist reach call
;;; and :sort-by, so the workstation refuses a list in any of them, and the
;;; file declares no structured argument (docs/security.md, "Data stays data").
(defdomain fleet (
  (:operator (!move ?robot ?from ?to)
    ((at ?robot ?from))
    ((at ?robot ?from))
    ((at ?robot ?to)))

  (:operator (!pickup ?robot ?block)
    ((at ?robot ?place) (holding ?robot nothing) (blockloc ?block ?place))
    ((holding ?robot nothing) (blockloc ?block ?place))
    ((holding ?robot ?block) (free ?place)))

  (:operator (!putdown ?robot ?block ?place)
    ((at ?robot ?place) (holding ?robot ?block) (free ?place))
    ((holding ?robot ?block) (free ?place))
    ((holding ?robot nothing) (blockloc ?block ?place)))

  ;; The truck: once BLOCK has left PLACE, the box queued behind it arrives there.
  (:operator (!!arrive ?next ?place ?block)
    ((behind ?next ?block) (free ?place))
    ((behind ?next ?block) (free ?place))
    ((blockloc ?next ?place)))

  ;; When ROBOT is next free, in decimetres driven.
  (:operator (!!busy ?robot ?old ?new)
    ((busy ?robot ?old))
    ((busy ?robot ?old))
    ((busy ?robot ?new)))

  (:method (goto ?robot ?to)
    ((at ?robot ?from))
    ((!move ?robot ?from ?to)))

  (:method (deliver ?robot ?block ?place ?home)
    ((blockloc ?block ?from))
    ((goto ?robot ?from)
     (!pickup ?robot ?block)
     (goto ?robot ?place)
     (!putdown ?robot ?block ?place)
     (goto ?robot ?home)))

  (:method (deliver-all)
    next-box
    (:sort-by ?order ((ramp ?from) (blockloc ?block ?from) (arrival ?block ?order)))
    ((unload-next ?block ?from) (deliver-all))
    all-done
    ()
    ())

  (:method (unload-next ?block ?from)
    (:sort-by ?key
      ((shelf ?to) (free ?to) (rank ?to ?shelf-rank) (dist ?from ?to ?carry)
       (home ?robot ?home) (busy ?robot ?busy) (rank ?robot ?robot-rank)
       (dist ?home ?from ?fetch) (dist ?to ?home ?back)
       (assign ?done (call + ?busy ?fetch ?carry ?back))
       (assign ?key (call + (call * ?done 10000) (call * ?shelf-rank 100) ?robot-rank))))
    ((!!busy ?robot ?busy ?done)
     (!move ?robot ?home ?from)
     (!pickup ?robot ?block)
     (truck ?from ?block)
     (!move ?robot ?from ?to)
     (!putdown ?robot ?block ?to)
     (!move ?robot ?to ?home)))

  (:method (truck ?place ?block)
    next-arrives
    ((behind ?next ?block))
    ((!!arrive ?next ?place ?block))
    none-queued
    ()
    ())))
