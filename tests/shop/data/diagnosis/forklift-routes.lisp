;;; The forklift domain with the map in it: !move follows a track, and goto
;;; searches the tracks depth first (never entering a node twice on the way
;;; to one destination).  The tests add (track A B) facts from a warehouse map.
(defdomain forklift-routes (
  (:operator (!move ?robot ?from ?to)
    ((at ?robot ?from) (track ?from ?to))
    ((at ?robot ?from))
    ((at ?robot ?to)))

  (:operator (!!visit ?robot ?goal ?node)
    ()
    ()
    ((visited ?robot ?goal ?node)))

  (:operator (!pickup ?robot ?block)
    ((at ?robot ?shelf) (holding ?robot nothing) (blockloc ?block ?shelf))
    ((holding ?robot nothing) (blockloc ?block ?shelf))
    ((holding ?robot ?block) (free ?shelf)))

  (:operator (!putdown ?robot ?block ?shelf)
    ((at ?robot ?shelf) (holding ?robot ?block) (free ?shelf))
    ((holding ?robot ?block) (free ?shelf))
    ((holding ?robot nothing) (blockloc ?block ?shelf)))

  (:method (unload ?robot ?block ?shelf)
    go-there-first
    ((blockloc ?block ?n))
    ((goto ?robot ?n)
     (!pickup ?robot ?block)
     (goto ?robot ?shelf)
     (!putdown ?robot ?block ?shelf)))

  (:method (goto ?robot ?goal)
    arrived
    ((at ?robot ?goal))
    ()
    one-track-on
    ((at ?robot ?from) (track ?from ?next) (not (visited ?robot ?goal ?next)))
    ((!!visit ?robot ?goal ?next)
     (!move ?robot ?from ?next)
     (goto ?robot ?goal)))))
