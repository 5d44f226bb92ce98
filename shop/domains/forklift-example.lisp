;;; The paper's problem (Fig. 7): unload block1 from node6 to node11.
(defproblem example forklift
  ((free node11) (blockloc block1 node6) (holding robot1 nothing) (at robot1 node1))
  ((unload robot1 block1 node11)))
