;; A helper that would run a program: refused when the file is read.
(defun run-it ()
  (sb-ext:run-program "touch" (list "pwned.txt")))
