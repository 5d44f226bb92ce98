;; A helper that would write a file: the sandbox refuses it when the file is loaded.
(defun save (x)
  (with-open-file (out "pwned.txt" :direction :output :if-exists :supersede)
    (print x out)))
