(defun neighbours (node)
  (let ((out nil))
    (dolist (e (shop2::query-current-state 'edge) (nreverse out))
      (when (eq (second e) node) (push (third e) out)))))

(defun shortest-path (from to)
  "Breadth-first search over the edge facts; the path as a list of nodes."
  (let ((parent (make-hash-table)) (queue (list from)))
    (setf (gethash from parent) from)
    (loop while queue do
      (let ((n (pop queue)))
        (when (eq n to)
          (return-from shortest-path
            (let ((path (list to)))
              (loop until (eq (car path) from)
                    do (push (gethash (car path) parent) path))
              path)))
        (dolist (m (neighbours n))
          (unless (gethash m parent)
            (setf (gethash m parent) n)
            (setf queue (append queue (list m)))))))
    nil))

(defun distances (from)
  (let ((d (make-hash-table)) (queue (list from)))
    (setf (gethash from d) 0)
    (loop while queue do
      (let ((n (pop queue)))
        (dolist (m (neighbours n))
          (unless (gethash m d)
            (setf (gethash m d) (1+ (gethash n d)))
            (setf queue (append queue (list m)))))))
    d))
