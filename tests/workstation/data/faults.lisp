;;; Domains that misbehave on purpose, to test how the workstation copes.
;;; The Lisp-evaluating methods only work under the real SHOP2 (SBCL backends).
(defdomain faults
  ((:operator (!noop) () () ())
   (:method (hang) ((eval (progn (sleep 1000) t))) ((!noop)))
   (:method (die) ((eval (sb-ext:exit :code 7 :abort t))) ((!noop)))
   (:method (flood) ((eval (loop (write-line "flooding flooding flooding flooding")))) ((!noop)))
   (:method (garbage) ((eval (progn (format t "~&Plans:~%(((!NOOP) 1.0 (oops~%") t))) ((!noop)))
   (:method (lisp-error) ((eval (error "deliberate failure in the domain"))) ((!noop)))))
