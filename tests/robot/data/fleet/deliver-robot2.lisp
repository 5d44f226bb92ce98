;;; Individual planning: one robot, one box, home again (what a fleet robot asks for itself).
(defproblem deliver-robot2 fleet
  ((free n25) (blockloc box3 n26) (holding robot2 nothing) (at robot2 n60))
  ((deliver robot2 box3 n25 n60)))
