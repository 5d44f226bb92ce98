;;;; Workstation's SHOP2 loader: builds SHOP2 from its source tree with ASDF,
;;;; without the test-only system that shop2.asd asks for at load time.
;;;;
;;;; Inputs come from the environment so that no path is ever spliced into Lisp
;;;; source text:
;;;;   WS_SHOP2_HOME    the SHOP2 source tree (the folder holding shop2.asd)
;;;;   WS_FASL_CACHE    where compiled files go (the source tree may be read-only)
;;;;   WS_EXTRA_SYSTEMS colon-separated folders holding .asd files (cl-iterate)
;;;;   WS_DRIVER        the workstation driver source to load after SHOP2
;;;;   WS_SAVE_CORE     when set, save a core to this path and exit

(require :asdf)

(defpackage :workstation-loader
  (:use :common-lisp))

(in-package :workstation-loader)

(defun env-directory (name)
  "The value of environment variable NAME as a directory pathname, or NIL."
  (let ((value (uiop:getenv name)))
    (when (and value (plusp (length value)))
      (uiop:ensure-directory-pathname value))))

;;; shop2.asd defines its test system with a class that inherits from
;;; ASDF::FIVEAM-TESTER-SYSTEM, and loads "fiveam-asdf" only to get that class.
;;; We never run SHOP2's own tests, so an empty class with the initargs the test
;;; system passes is enough, and ASDF is told the system is already present.
(defclass asdf::fiveam-tester-system (asdf:system)
  ((asdf::test-names :initarg :test-names :initform nil)
   (asdf::num-checks :initarg :num-checks :initform nil)
   (asdf::test-package :initarg :default-test-package :initform nil)))
(export 'asdf::fiveam-tester-system :asdf)
(asdf:register-preloaded-system "fiveam-asdf" :version "2.0")

(defun configure-asdf ()
  "Point ASDF at SHOP2, cl-iterate and a private fasl cache."
  (let ((home (or (env-directory "WS_SHOP2_HOME")
                  (error "WS_SHOP2_HOME is not set")))
        (cache (or (env-directory "WS_FASL_CACHE")
                   (error "WS_FASL_CACHE is not set")))
        (extra (uiop:getenv "WS_EXTRA_SYSTEMS")))
    (setf asdf:*central-registry*
          (append (list home)
                  (mapcar #'uiop:ensure-directory-pathname
                          (remove "" (uiop:split-string (or extra "") :separator ":")
                                  :test #'string=))
                  asdf:*central-registry*))
    (asdf:initialize-output-translations
     `(:output-translations
       :ignore-inherited-configuration
       (t (,cache :**/ :*.*.*))))))

(defun load-quietly ()
  "Compile (first time) and load SHOP2 with every compiler message silenced,
so that the planner's standard output holds only what SHOP2 prints for a plan."
  (let ((*compile-verbose* nil) (*compile-print* nil)
        (*load-verbose* nil) (*load-print* nil)
        (*standard-output* (make-broadcast-stream))
        (*error-output* (make-broadcast-stream))
        (*trace-output* (make-broadcast-stream)))
    (handler-bind ((warning #'muffle-warning)
                   (sb-ext:compiler-note #'muffle-warning))
      (asdf:load-system :shop2 :verbose nil)
      (let ((driver (uiop:getenv "WS_DRIVER")))
        (when (and driver (plusp (length driver)))
          (let ((fasl (merge-pathnames "workstation-driver.fasl"
                                       (env-directory "WS_FASL_CACHE"))))
            ;; Compile only when the driver changed, so forks that load the
            ;; compiled files do not pay for a compilation each time.
            (unless (and (probe-file fasl)
                         (>= (file-write-date fasl) (file-write-date driver)))
              (compile-file driver :output-file fasl))
            (load fasl)))))))

(configure-asdf)
(load-quietly)
(declaim (sb-ext:muffle-conditions style-warning sb-ext:compiler-note))

(let ((core (uiop:getenv "WS_SAVE_CORE")))
  (when (and core (plusp (length core)))
    (sb-ext:save-lisp-and-die core :executable nil)))
