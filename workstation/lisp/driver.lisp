;;;; The workstation's side of a SHOP2 process.  Two entry points:
;;;;
;;;; RUN-ONCE: the paper's path.  The command line (after
;;;;   --end-toplevel-options) names a domain file, a problem file and the
;;;;   problem's name; SHOP2 loads both and prints its plans with
;;;;   :verbose :plans.  Exit 0 when a plan was found, 1 when none, 2 on error.
;;;;
;;;; SERVE: a warm process for the pool.  It reads requests from standard input,
;;;;   one header line each, and answers on standard output, ending every answer
;;;;   with a sentinel line carrying the request's token:
;;;;     PLAN <token> <domain-file> <problem-name> <nbytes>\n<nbytes of problem text>
;;;;   answer: SHOP2's own printout, then  ;;WS-END <token> <status>
;;;;   where status is PLAN, NOPLAN or ERROR (an ERROR answer is preceded by
;;;;   a line  ;;WS-ERROR <message on one line>).
;;;;   Fields are separated by tab characters.  The problem text is read with
;;;;   *READ-EVAL* off; it comes from the workstation's own problem writer, and
;;;;   no list in its facts and tasks may start with a Lisp operator
;;;;   (CHECK-PROBLEM-DATA; docs/security.md, "Data stays data").

(defpackage :workstation-driver
  (:use :common-lisp)
  (:export #:run-once #:serve))

(in-package :workstation-driver)

(defun program-arguments ()
  "The arguments that follow --end-toplevel-options (SBCL removes the runtime's
and the toplevel's own options from *POSIX-ARGV*, keeping the program name first)."
  (rest sb-ext:*posix-argv*))

(defun problem-symbol (name)
  (intern (string-upcase name) :shop2-user))

(defun one-line (condition)
  "CONDITION's report on a single line, so that it fits in one protocol line."
  (substitute #\Space #\Newline
              (substitute #\Space #\Return
                          (handler-case (princ-to-string condition)
                            (error () "unprintable error")))))

;;; A request's data never runs.  The workstation refuses a list where the
;;; domain declares none, quotes one it declares as a constant, and passes a
;;; pattern list only when no list in it starts with an operator it knows of;
;;; this image knows every one (its own functions, macros and special
;;; operators, and whatever the domain's Lisp defined), so it looks again
;;; before a problem is planned.  A quoted argument is a constant: skipped.
(defun operator-list-in (term)
  "The first list in TERM (itself included) whose head names a function, macro or special operator."
  (when (consp term)
    (if (and (symbolp (car term))
             (or (fboundp (car term)) (special-operator-p (car term))))
        term
        (loop for rest on term
              thereis (operator-list-in (car rest))
              while (consp (cdr rest))))))

(defun problem-atoms (tasks)
  "The task atoms of a DEFPROBLEM task list, through :ORDERED, :UNORDERED, :TASK and :IMMEDIATE."
  (cond ((atom tasks) nil)
        ((member (first tasks) '(:ordered :unordered)) (mapcan #'problem-atoms (copy-list (rest tasks))))
        ((keywordp (first tasks)) (problem-atoms (list (remove-if #'keywordp tasks))))
        ((symbolp (first tasks)) (list tasks))
        (t (mapcan #'problem-atoms (copy-list tasks)))))

(defun check-problem-data (form)
  "Signal an error if FORM, a DEFPROBLEM, holds an argument that Lisp would run."
  (when (and (consp form) (symbolp (first form)) (string= (symbol-name (first form)) "DEFPROBLEM")
             (>= (length form) 5))
    (dolist (atom (append (copy-list (fourth form)) (problem-atoms (fifth form))))
      (when (consp atom)
        (loop for arg in (rest atom)
              for position from 1
              for found = (and (consp arg) (not (eq (car arg) 'quote)) (operator-list-in arg))
              when found
                do (error "~A" (let ((*package* (find-package :shop2-user)) (*print-pretty* nil))
                                 (format nil "expected argument ~D of ~(~S~) to be data, found the list ~(~S~), ~
                                              which starts with ~(~S~), a Lisp operator"
                                         position atom found (car found)))))))))

;;; A domain file is loaded as SHOP2's own example systems load theirs: compiled
;;; first, then its compiled file loaded.  That is what runs the forms a file
;;; keeps for load time, (eval-when (:load-toplevel) (define-the-domain)), which
;;; a plain LOAD of the source skips; and *COMPILE-FILE-TRUENAME* is the file's
;;; own while it is read, for the #. pathname idioms of :include.  The compiled
;;; file goes to WS_DOMAIN_FASLS (the domain folder may be read-only), named
;;; after the source and its write date, and is reused until the file changes;
;;; it is written under a private name and renamed, so concurrent forks agree.
(defun domain-fasl-directory ()
  (let ((value (sb-ext:posix-getenv "WS_DOMAIN_FASLS")))
    (if (and value (plusp (length value)))
        (pathname (if (char= (char value (1- (length value))) #\/) value (concatenate 'string value "/")))
        (error "WS_DOMAIN_FASLS is not set: the workstation names where compiled domain files go"))))

(defun domain-fasl (source)
  "Where the compiled form of SOURCE (a truename) goes: unique per path and write date."
  (let ((stem (remove-if-not (lambda (c) (or (alphanumericp c) (char= c #\-)))
                             (or (pathname-name source) "domain"))))
    (merge-pathnames (format nil "~A-~36R-~D.fasl" stem (sxhash (namestring source)) (file-write-date source))
                     (domain-fasl-directory))))

(defun load-domain-file (path)
  "Compile PATH (once per version of the file) and load the compiled file, in package SHOP2-USER."
  (let* ((source (truename path))
         (fasl (domain-fasl source))
         (*package* (find-package :shop2-user)))
    (unless (probe-file fasl)
      (ensure-directories-exist fasl)
      (let ((partial (make-pathname :type (format nil "~D-partial" (sb-unix:unix-getpid)) :defaults fasl)))
        (let ((*standard-output* (make-broadcast-stream))
              (*error-output* (make-broadcast-stream))
              (*compile-verbose* nil) (*compile-print* nil))
          (handler-bind ((warning #'muffle-warning))
            (unless (compile-file source :output-file partial)
              (error "could not compile domain file ~A" (namestring source)))))
        (rename-file partial fasl)))
    ;; Loading prints what SHOP2 prints for a source load (Defining domain ...): the paper's output.
    (load fasl)))

(defun load-problem-stream (stream)
  "Evaluate the DEFPROBLEM forms of STREAM with the reader's #. disabled, once their data is checked."
  (let ((*package* (find-package :shop2-user))
        (*read-eval* nil))
    (loop with eof = (gensym)
          for form = (read stream nil eof)
          until (eq form eof)
          do (check-problem-data form)
             (eval form))))

(defun plan-and-print (problem-name &key (gc t))
  "Run SHOP2 as the paper did; return true when it found a plan.  A warm
process passes GC NIL: SHOP2's default full collection before every search
costs more than planning a small problem."
  (let ((*package* (find-package :shop2-user)))
    (not (null (shop2:find-plans (problem-symbol problem-name)
                                 :which :first :verbose :plans :gc gc)))))

(defun run-once ()
  (destructuring-bind (domain-file problem-file problem-name &rest ignored)
      (program-arguments)
    (declare (ignore ignored))
    (handler-case
        (let ((*package* (find-package :shop2-user)))
          (load-domain-file domain-file)
          (with-open-file (in problem-file) (load-problem-stream in))
          (let ((found (plan-and-print problem-name)))
            (finish-output)
            (sb-ext:exit :code (if found 0 1) :abort t)))
      (serious-condition (c)
        (finish-output)
        (format *error-output* "~&SHOP2 ERROR: ~A~%" (one-line c))
        (finish-output *error-output*)
        (sb-ext:exit :code 2 :abort t)))))

;;; The pool keeps each domain loaded; a domain file is reloaded when it changes.
(defvar *loaded-domains* (make-hash-table :test #'equal))

(defun ensure-domain (path)
  (let ((stamp (file-write-date path)))
    (unless (eql (gethash path *loaded-domains*) stamp)
      (load-domain-file path)
      (setf (gethash path *loaded-domains*) stamp))))

(defun split-tabs (line)
  (loop with start = 0
        for pos = (position #\Tab line :start start)
        collect (subseq line start pos)
        while pos
        do (setf start (1+ pos))))

(defun read-exactly (n)
  (let* ((text (make-string n))
         (got (read-sequence text *standard-input*)))
    (subseq text 0 got)))

(defun answer (token status)
  (format t "~&;;WS-END ~A ~A~%" token status)
  (finish-output))

(defun serve-one (fields)
  "PLAN plans the problem text that follows; LOAD only loads the domain file
(the pool preloads its domains so the first robot does not wait for it)."
  (destructuring-bind (verb token domain-file problem-name nbytes) fields
    (let ((text (read-exactly (parse-integer nbytes))))
      (handler-case
          (let ((*package* (find-package :shop2-user)))
            (ensure-domain domain-file)
            (cond ((string= verb "LOAD") (answer token "LOADED"))
                  ((string= verb "PLAN")
                   (with-input-from-string (in text) (load-problem-stream in))
                   (let ((found (unwind-protect (plan-and-print problem-name :gc nil)
                                  ;; A long-lived process must not keep every problem it was sent.
                                  (shop2::delete-problem (problem-symbol problem-name)))))
                     (answer token (if found "PLAN" "NOPLAN"))))
                  (t (error "unknown request ~S" verb))))
        (serious-condition (c)
          (format t "~&;;WS-ERROR ~A~%" (one-line c))
          (answer token "ERROR"))))))

(defun warm-up ()
  "Plan a tiny built-in problem once, silently: SHOP2's first search in a
process is several times slower than later ones."
  (let ((*standard-output* (make-broadcast-stream))
        (*package* (find-package :shop2-user)))
    (eval (read-from-string
           "(shop2:defdomain ws-warm-up ((:operator (!ws-step ?x) ((ws-item ?x)) () ((ws-done ?x)))
              (:method (ws-goal) ((ws-item ?x)) ((!ws-step ?x)))))"))
    (eval (read-from-string
           "(shop2:defproblem ws-warm-up-problem ws-warm-up ((ws-item ws-a)) ((ws-goal)))"))
    (shop2:find-plans (problem-symbol "ws-warm-up-problem") :verbose 0 :gc nil)))

(defun serve ()
  (warm-up)
  (format t "~&;;WS-READY~%")
  (finish-output)
  (loop for line = (read-line *standard-input* nil nil)
        while line
        do (let ((fields (split-tabs (string-right-trim '(#\Return) line))))
             (if (= (length fields) 5)
                 (serve-one fields)
                 (progn (format t "~&;;WS-ERROR malformed request header~%")
                        (answer "-" "ERROR")))))
  (sb-ext:exit :code 0 :abort t))
