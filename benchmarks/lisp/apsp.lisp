;;; All-pairs shortest paths over the graph of the current state's EDGE facts,
;;; (edge FROM TO WEIGHT), as a SHOP2 domain's helper file would compute it.
;;; The benchmark runs this same file under our interpreter and compiled by SBCL.

(defun node-index (edges)
  "A hash table from each node of EDGES to a small integer, and the node count."
  (let ((index (make-hash-table :test 'eq))
        (n 0))
    (dolist (e edges)
      (dolist (node (list (second e) (third e)))
        (unless (gethash node index)
          (setf (gethash node index) n)
          (incf n))))
    (values index n)))

(defun floyd-warshall (edges)
  "Distances between all pairs of nodes (NIL: unreachable), and the node index."
  (multiple-value-bind (index n) (node-index edges)
    (let ((dist (make-array (list n n) :initial-element nil)))
      (dotimes (i n)
        (setf (aref dist i i) 0))
      (dolist (e edges)
        (let ((i (gethash (second e) index))
              (j (gethash (third e) index))
              (w (fourth e)))
          (when (or (null (aref dist i j)) (< w (aref dist i j)))
            (setf (aref dist i j) w))))
      (dotimes (k n)
        (dotimes (i n)
          (let ((ik (aref dist i k)))
            (when ik
              (dotimes (j n)
                (let ((kj (aref dist k j)))
                  (when kj
                    (let ((new (+ ik kj))
                          (old (aref dist i j)))
                      (when (or (null old) (< new old))
                        (setf (aref dist i j) new))))))))))
      (values dist index))))

(defun adjacency (edges)
  "A hash table from each node to the list of its successors."
  (let ((succ (make-hash-table :test 'eq)))
    (dolist (e (reverse edges))
      (push (third e) (gethash (second e) succ)))
    succ))

(defun bfs-hops (source succ)
  "A hash table from each node reachable from SOURCE to its distance in edges."
  (let ((hops (make-hash-table :test 'eq))
        (queue (list source))
        (tail nil))
    (setf tail queue)
    (setf (gethash source hops) 0)
    (loop while queue
          do (let ((node (pop queue)))
               (when (null queue) (setf tail nil))
               (dolist (next (gethash node succ))
                 (unless (gethash next hops)
                   (setf (gethash next hops) (1+ (gethash node hops)))
                   (let ((cell (list next)))
                     (if tail
                         (setf (cdr tail) cell tail cell)
                         (setf queue cell tail cell)))))))
    hops))

(defparameter *apsp-calls* 0
  "How many times a precondition asked for a distance (a global the helpers update).")

(defun shortest-distance (from to)
  "The weighted distance from FROM to TO over the current state's edges (Floyd-Warshall)."
  (incf *apsp-calls*)
  (multiple-value-bind (dist index) (floyd-warshall (query-current-state 'edge))
    (aref dist (gethash from index) (gethash to index))))

(defun total-hops ()
  "The sum of the hop distances between all pairs of connected nodes (a BFS from every node)."
  (let* ((edges (query-current-state 'edge))
         (succ (adjacency edges))
         (total 0))
    (maphash (lambda (node successors)
               (declare (ignore successors))
               (maphash (lambda (other hops)
                          (declare (ignore other))
                          (incf total hops))
                        (bfs-hops node succ)))
             succ)
    total))
