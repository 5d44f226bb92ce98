(in-package :shop2-user)
(defproblem p1 split ((at box1 dock) (link dock shelf)) ((deliver box1)))
