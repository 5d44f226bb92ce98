"""The special forms and macros, one family at a time (expected values as SBCL prints them)."""

from __future__ import annotations

import pytest
from lisp_run import run

from shop.lisp import LispProgramError, LispRuntimeError

BINDING = [
    ("(let ((x 1) (y 2)) (list x y (+ x y)))", "(1 2 3)"),
    ("(let ((x 1)) (let ((x 2) (y x)) (list x y)))", "(2 1)"),
    ("(let* ((x 1) (y (+ x 1))) (list x y))", "(1 2)"),
    ("(let (a (b) (c 3)) (list a b c))", "(NIL NIL 3)"),
    ("(let ((x 1)) (setq x (+ x 1) x (* x 10)) x)", "20"),
    ("(let ((x 1) (y 2)) (psetq x y y x) (list x y))", "(2 1)"),
    ("(defparameter *x* 1) (defun get-x () *x*) (list (let ((*x* 2)) (get-x)) (get-x))", "(2 1)"),
    ("(defvar *v* 1) (defvar *v* 2) *v*", "1"),
    ("(defparameter *p* 1) (defparameter *p* 2) *p*", "2"),
    ("(defconstant +c+ 42) (* +c+ 2)", "84"),
    ("(defvar *u*) (boundp '*u*)", "NIL"),
    ("(multiple-value-bind (q r) (floor 17 5) (list q r))", "(3 2)"),
    ("(multiple-value-bind (a b c) (values 1 2) (list a b c))", "(1 2 NIL)"),
    ("(defun two () (values 'x 'y)) (multiple-value-list (two))", "(X Y)"),
    ("(defun tail () (two)) (defun two () (values 1 2)) (multiple-value-list (tail))", "(1 2)"),
    ("(multiple-value-list (values))", "NIL"),
    ("(nth-value 1 (truncate 7 2))", "1"),
    ("(let (a b) (multiple-value-setq (a b) (floor 9 4)) (list a b))", "(2 1)"),
    ("(destructuring-bind (a (b c) &rest d) '(1 (2 3) 4 5) (list a b c d))", "(1 2 3 (4 5))"),
    ("(destructuring-bind (a &key (b 9) c) '(1 :c 3) (list a b c))", "(1 9 3)"),
]

CONTROL = [
    ("(if nil 1 2)", "2"),
    ("(if 0 'zero-is-true 'no)", "ZERO-IS-TRUE"),
    ("(if nil 1)", "NIL"),
    ("(when (> 2 1) 'a 'b)", "B"),
    ("(unless (> 2 1) 'a)", "NIL"),
    ("(cond ((= 1 2) 'a) ((= 1 1) 'b) (t 'c))", "B"),
    ("(cond ((assoc 'b '((a 1) (b 2)))) (t 'none))", "(B 2)"),
    ("(cond)", "NIL"),
    ("(case 3 ((1 2) 'low) (3 'three) (otherwise 'other))", "THREE"),
    ("(case 'x ((a b) 1) (t 2))", "2"),
    ("(case nil ((nil) 'found-nil) (t 'no))", "FOUND-NIL"),
    ("(ecase 2 (1 'a) (2 'b))", "B"),
    ("(typecase 1.5 (integer 'int) (float 'flt) (t 'other))", "FLT"),
    ("(typecase \"s\" (symbol 'sym) (string 'str))", "STR"),
    ("(and 1 2 3)", "3"),
    ("(and 1 nil 3)", "NIL"),
    ("(and)", "T"),
    ("(or nil 2 3)", "2"),
    ("(or)", "NIL"),
    ("(not 3)", "NIL"),
    ("(progn 1 2 3)", "3"),
    ("(prog1 1 2 3)", "1"),
    ("(prog2 1 2 3)", "2"),
    ("(let ((x 0)) (list (prog1 x (setq x 5)) x))", "(0 5)"),
    ("(block b 1 (return-from b 2) 3)", "2"),
    ("(block nil (return 7) 8)", "7"),
    ("(block outer (block inner (return-from outer 'o)) 'i)", "O"),
    ("(defun f (l) (dolist (x l) (when (evenp x) (return-from f x))) 'none) (list (f '(1 4 5)) (f '(1)))",
     "(4 NONE)"),
    ("(defun g (f) (funcall f)) (block b (g (lambda () (return-from b 'escaped))) 'not)", "ESCAPED"),
    ("(catch 'done (throw 'done 42) 1)", "42"),
    ("(catch 'a (catch 'b (throw 'a 1)) 2)", "1"),
    ("(let ((log nil)) (catch 'x (unwind-protect (throw 'x 1) (push 'cleanup log))) log)", "(CLEANUP)"),
    ("(unwind-protect 1 2)", "1"),
    ("(handler-case (error \"boom ~a\" 1) (error (e) (format nil \"caught: ~a\" e)))", '"caught: boom 1"'),
    ("(handler-case (car 5) (type-error () 'type-error))", "TYPE-ERROR"),
    ("(handler-case (/ 1 0) (division-by-zero () 'div0))", "DIV0"),
    ("(handler-case (undefined-function-xyz) (undefined-function () 'undef))", "UNDEF"),
    ("(handler-case 5 (error () 'no))", "5"),
    ("(ignore-errors (error \"x\"))", "NIL"),
    ("(ignore-errors 3)", "3"),
    ("(handler-case (assert (= 1 2)) (error () 'assertion))", "ASSERTION"),
    ("(handler-case (check-type 1 symbol) (error () 'checked))", "CHECKED"),
]

LOOPS = [
    ("(dotimes (i 3 i))", "3"),
    ("(let (r) (dotimes (i 3) (push i r)) r)", "(2 1 0)"),
    ("(let (r) (dolist (x '(1 2 3) (nreverse r)) (push (* x x) r)))", "(1 4 9)"),
    ("(dolist (x '(1 2 3)) (when (= x 2) (return 'two)))", "TWO"),
    ("(do ((i 0 (1+ i)) (acc nil (cons i acc))) ((>= i 4) acc))", "(3 2 1 0)"),
    ("(do ((i 0 (1+ i)) (j 10 (- j i))) ((> i 3) (list i j)))", "(4 4)"),
    ("(do* ((i 0 (1+ i)) (j 10 (- j i))) ((> i 3) (list i j)))", "(4 0)"),
    ("(let ((i 0)) (loop (incf i) (when (> i 4) (return i))))", "5"),
    ("(loop for i from 1 to 3 collect i)", "(1 2 3)"),
    ("(loop for i from 1 to 3 collect i into r finally (return (list r i)))", "((1 2 3) 4)"),
    ("(loop for i below 3 finally (return i))", "3"),
    ("(loop for i from 10 downto 7 collect i)", "(10 9 8 7)"),
    ("(loop for i from 0 below 10 by 3 collect i)", "(0 3 6 9)"),
    ("(loop for i from 5 above 2 collect i)", "(5 4 3)"),
    ("(loop for x in '(1 2 3) for y = (* x 10) collect y)", "(10 20 30)"),
    ("(loop for x in '(a b c) for i from 0 collect (cons i x))", "((0 . A) (1 . B) (2 . C))"),
    ("(loop for i below 3 for j = 10 then (+ j 1) collect (list i j))", "((0 10) (1 11) (2 12))"),
    ("(loop for (a b) in '((1 2) (3 4)) collect (+ a b))", "(3 7)"),
    ("(loop for (a . b) in '((1 . 2) (3 . 4)) collect (list b a))", "((2 1) (4 3))"),
    ("(loop for x on '(1 2 3) collect x)", "((1 2 3) (2 3) (3))"),
    ("(loop for x in '(1 2 3 4 5) by #'cddr collect x)", "(1 3 5)"),
    ("(loop for x across #(1 2 3) sum x)", "6"),
    ("(loop for c across \"abc\" collect c)", "(#\\a #\\b #\\c)"),
    ("(loop repeat 3 collect 'z)", "(Z Z Z)"),
    ("(loop for x in '(1 2 3 4) when (evenp x) collect x else collect (- x))", "(-1 2 -3 4)"),
    ("(loop for x in '(1 2 3 4) unless (evenp x) collect x and sum x into s finally (return s))", "4"),
    ("(loop for x in '(1 2 3) when (> x 1) collect it)", "(T T)"),
    ("(loop for x in '(1 2 3) thereis (and (> x 1) x))", "2"),
    ("(loop for x in '(1 2) always (< x 5))", "T"),
    ("(loop for x in '(1 7) never (> x 5))", "NIL"),
    ("(loop with a = 1 and b = 2 return (+ a b))", "3"),
    ("(loop for x in '(1 5 2) maximize x)", "5"),
    ("(loop for x in '(3 1 2) minimize x into m finally (return m))", "1"),
    ("(loop for x in nil maximize x)", "0"),
    ("(loop for x in '(1 2 3 4) while (< x 3) collect x)", "(1 2)"),
    ("(loop for x in '(1 2 3 4) until (> x 2) collect x)", "(1 2)"),
    ("(loop for i from 1 to 3 append (list i i))", "(1 1 2 2 3 3)"),
    ("(loop for i from 1 to 3 nconc (list i))", "(1 2 3)"),
    ("(loop for x in '(t nil t) count x)", "2"),
    ("(loop named outer for i below 3 do (loop for j below 3 do (when (= j 1) (return-from outer (list i j)))))",
     "(0 1)"),
    ("(let ((h (make-hash-table))) (setf (gethash 'a h) 1 (gethash 'b h) 2) "
     "(loop for k being the hash-keys of h using (hash-value v) collect (list k v)))", "((A 1) (B 2))"),
    ("(let ((h (make-hash-table))) (setf (gethash 'a h) 1) (loop for v being each hash-value in h collect v))",
     "(1)"),
    ("(let (r) (loop for x in '(1 2) initially (push 'start r) do (push x r) finally (push 'end r)) (reverse r))",
     "(START 1 2 END)"),
    ("(loop for i of-type fixnum from 1 to 2 collect i)", "(1 2)"),
    ("(loop for x in '(1 2 3) collect x do (when (= x 2) (loop-finish)))", "(1 2)"),
    ("(loop for j below 3 do (when (= j 1) (loop-finish)) finally (return j))", "1"),
    ("(let ((fs nil)) (dotimes (i 3) (push (lambda () i) fs)) (mapcar #'funcall fs))", "(3 3 3)"),
    ("(let ((fs nil)) (dolist (x '(a b c)) (push (lambda () x) fs)) (mapcar #'funcall fs))", "(C B A)"),
    ("(let ((fs nil)) (dotimes (i 3) (let ((j i)) (push (lambda () j) fs))) (mapcar #'funcall fs))", "(2 1 0)"),
]

FUNCTIONS = [
    ("(defun sq (x) (* x x)) (sq 7)", "49"),
    ("(defun fact (n) (if (<= n 1) 1 (* n (fact (- n 1))))) (fact 20)", "2432902008176640000"),
    ("(defun opt (a &optional (b (* a 2)) (c nil c-p)) (list a b c c-p)) (list (opt 1) (opt 1 5 6))",
     "((1 2 NIL NIL) (1 5 6 T))"),
    ("(defun rest-args (a &rest r) (list a r)) (rest-args 1 2 3)", "(1 (2 3))"),
    ("(defun kw (a &key (b 2) c ((:dee d) 4)) (list a b c d)) (kw 1 :c 3 :dee 5)", "(1 2 3 5)"),
    ("(defun kw2 (&key a &allow-other-keys) a) (kw2 :z 1 :a 2)", "2"),
    ("(defun aux (a &aux (b (* a 3))) b) (aux 2)", "6"),
    ("(defun doc (x) \"a docstring\" (declare (ignore x)) 'ok) (doc 1)", "OK"),
    ("(funcall (lambda (x) (+ x 1)) 2)", "3"),
    ("((lambda (x y) (list y x)) 1 2)", "(2 1)"),
    ("(funcall #'+ 1 2 3)", "6"),
    ("(funcall 'max 3 9 2)", "9"),
    ("(apply #'+ 1 2 '(3 4))", "10"),
    ("(apply 'list '(a b))", "(A B)"),
    ("(defun add1 (x) (1+ x)) (mapcar #'add1 '(1 2))", "(2 3)"),
    ("(mapcar (function car) '((a) (b)))", "(A B)"),
    ("(flet ((sq (x) (* x x))) (sq 7))", "49"),
    ("(defun f () 'global) (flet ((f () 'local) (g () (f))) (list (f) (g)))", "(LOCAL GLOBAL)"),
    ("(labels ((ev (n) (if (zerop n) t (od (1- n)))) (od (n) (if (zerop n) nil (ev (1- n))))) (list (ev 10) (od 7)))",
     "(T T)"),
    ("(labels ((f (n) (if (zerop n) 0 (+ n (f (1- n)))))) (mapcar #'f '(3 4)))", "(6 10)"),
    ("(let ((c 0)) (let ((inc (lambda () (incf c)))) (funcall inc) (funcall inc) c))", "2"),
    ("(defun make-counter () (let ((n 0)) (lambda () (incf n)))) "
     "(let ((a (make-counter)) (b (make-counter))) (funcall a) (funcall a) (list (funcall a) (funcall b)))", "(3 1)"),
    ("(let ((x 5)) (defun get-x () x)) (get-x)", "5"),
    ("(defun adder (n) #'(lambda (x) (+ x n))) (funcall (adder 3) 4)", "7"),
    ("(funcall (complement #'evenp) 3)", "T"),
    ("(mapcar (constantly 1) '(a b))", "(1 1)"),
    ("(defun f (x) (* x 2)) (defun f (x) (* x 3)) (f 2)", "6"),
    ("(defun uses-later (x) (later x)) (defun later (x) (list 'later x)) (uses-later 1)", "(LATER 1)"),
    ("(fboundp 'car)", "T"),
    ("(functionp #'car)", "T"),
]

PLACES = [
    ("(let ((l (list 1 2 3))) (setf (second l) 'b (car l) 'a) l)", "(A B 3)"),
    ("(let ((l (list 1 2 3))) (setf (nth 2 l) 'c) l)", "(1 2 C)"),
    ("(let ((l (list 1 2 3))) (setf (cdr l) '(x)) l)", "(1 X)"),
    ("(let ((l (list (list 1 2)))) (setf (cadar l) 'z) l)", "((1 Z))"),
    ("(let ((l (list 1 2))) (setf (first l) 9 (rest l) nil) l)", "(9)"),
    ("(let ((x (list 1 2))) (push 0 x) (list (pop x) x))", "(0 (1 2))"),
    ("(let ((x nil)) (pushnew 1 x) (pushnew 1 x) (pushnew 2 x) x)", "(2 1)"),
    ("(let ((x (list (list 1)))) (pushnew (list 1) x :test #'equal) x)", "((1))"),
    ("(let ((x 5)) (incf x) (decf x 3) x)", "3"),
    ("(let ((a (make-array 3 :initial-element 0))) (incf (aref a 1) 5) (decf (aref a 2)) a)", "#(0 5 -1)"),
    ("(let ((h (make-hash-table))) (incf (gethash 'k h 0)) (incf (gethash 'k h 0) 2) (gethash 'k h))", "3"),
    ("(let ((h (make-hash-table))) (push 1 (gethash 'k h)) (push 2 (gethash 'k h)) (gethash 'k h))", "(2 1)"),
    ("(let ((a (make-array '(2 2) :initial-element 0))) (setf (aref a 1 0) 'x) a)", "#2A((0 0) (X 0))"),
    ("(let ((v (vector 1 2 3))) (setf (svref v 0) 'a (elt v 2) 'c) v)", "#(A 2 C)"),
    ("(let ((i 0) (a (make-array 3 :initial-element 0))) (incf (aref a (incf i))) (list i a))", "(1 #(0 1 0))"),
    ("(let ((m (make-array '(3 3) :initial-element 0))) (dotimes (i 3) (dotimes (j 3) (setf (aref m i j) (+ i j)))) m)",
     "#2A((0 1 2) (1 2 3) (2 3 4))"),
    ("(let ((m (make-array '(2 2) :initial-contents '((1 2) (3 4)))) (i 0) (acc nil)) "
     "(dotimes (j 2) (push (aref m i j) acc) (setq i 1)) acc)", "(4 1)"),
    ("(let ((m (make-array '(2 2) :initial-contents '((1 2) (3 4)))) (acc nil)) "
     "(dotimes (i 2) (dotimes (j 2) (let ((i (- 1 i))) (push (aref m i j) acc)))) acc)", "(2 1 4 3)"),
    ("(let ((a 1) (b 2)) (rotatef a b) (list a b))", "(2 1)"),
    ("(let ((a 1) (b 2)) (list (shiftf a b 3) a b))", "(1 2 3)"),
    ("(let ((p (list :a 1))) (setf (getf p :b) 2 (getf p :a) 0) (list (getf p :a) (getf p :b)))", "(0 2)"),
    ("(let ((v (make-array 2 :fill-pointer 0 :adjustable t))) (vector-push-extend 'a v) (vector-push-extend 'b v) "
     "(vector-push-extend 'c v) (list v (length v) (fill-pointer v)))", "(#(A B C) 3 3)"),
]

STRUCTURES = [
    ("(defstruct point x (y 0)) (let ((p (make-point :x 1))) (setf (point-y p) 5) (incf (point-x p)) "
     "(list p (point-p p) (point-p 3) (point-x (copy-point p)) (typep p 'point) (type-of p) "
     "(equalp p (make-point :x 2 :y 5))))", "(#S(POINT :X 2 :Y 5) T NIL 2 T POINT T)"),
    ("(defstruct (node (:conc-name n-) (:constructor new-node)) \"doc\" label (edges nil)) "
     "(let ((n (new-node :label 'a))) (push 1 (n-edges n)) n)", "#S(NODE :LABEL A :EDGES (1))"),
]

QUOTING = [
    ("'(a b c)", "(A B C)"),
    ("''x", "'X"),
    ("'#'f", "#'F"),
    ("(quote (1 . 2))", "(1 . 2)"),
    ("`(a ,(+ 1 2) ,@(list 4 5) b)", "(A 3 4 5 B)"),
    ("(let ((b 3)) `(a . ,b))", "(A . 3)"),
    ("(let ((l '(1 2))) `(,@l))", "(1 2)"),
    ("(let ((l '(1 2))) `(x ,@l y ,@l))", "(X 1 2 Y 1 2)"),
    ("(let ((x 1)) `#(a ,x))", "#(A 1)"),
    ("`(1 `(2 ,(3 ,(+ 1 3))))", "(1 `(2 ,(3 4)))"),
    ("#(1 2 3)", "#(1 2 3)"),
    ("(list #\\a #\\Space #\\( \"s\\\"q\" :key t nil)", '(#\\a #\\Space #\\( "s\\"q" :KEY T NIL)'),
    ("'|Mixed Case|", "|Mixed Case|"),
]

TOPLEVEL = [
    ("(in-package :shop2-user) (defpackage :helpers (:use :cl)) (export 'foo) 1", "1"),
    ("(eval-when (:compile-toplevel :load-toplevel :execute) (defun ew () 'yes)) (ew)", "YES"),
    ("(eval-when (:compile-toplevel) (defun never () 1)) (fboundp 'never)", "NIL"),
    ("(declaim (optimize (speed 3))) (declaim (special *d*)) (defun f () *d*) (let ((*d* 5)) (f))", "5"),
    ("(progn (defun p1 () 1) (defun p2 () 2)) (list (p1) (p2))", "(1 2)"),
    ("(cl-user::list 1 shop2::nil)", "(1 NIL)"),
    ("#+sbcl 'sbcl-only #-sbcl 'other", "SBCL-ONLY"),
    ("(list #+(or allegro sbcl) 1 #-(and sbcl) 2)", "(1)"),
]


@pytest.mark.parametrize(("text", "expected"), BINDING)
def test_binding_forms(text: str, expected: str) -> None:
    assert run(text) == expected


@pytest.mark.parametrize(("text", "expected"), CONTROL)
def test_control_forms(text: str, expected: str) -> None:
    assert run(text) == expected


@pytest.mark.parametrize(("text", "expected"), LOOPS)
def test_iteration_forms(text: str, expected: str) -> None:
    assert run(text) == expected


@pytest.mark.parametrize(("text", "expected"), FUNCTIONS)
def test_function_forms(text: str, expected: str) -> None:
    assert run(text) == expected


@pytest.mark.parametrize(("text", "expected"), PLACES)
def test_setf_places(text: str, expected: str) -> None:
    assert run(text) == expected


@pytest.mark.parametrize(("text", "expected"), STRUCTURES)
def test_defstruct(text: str, expected: str) -> None:
    assert run(text) == expected


@pytest.mark.parametrize(("text", "expected"), QUOTING)
def test_quote_backquote_and_literals(text: str, expected: str) -> None:
    assert run(text) == expected


@pytest.mark.parametrize(("text", "expected"), TOPLEVEL)
def test_top_level_package_and_definition_forms(text: str, expected: str) -> None:
    assert run(text) == expected


ERRORS = [
    ("(car 5)", LispRuntimeError, "car: expected a list, found 5"),
    ("(defun f (x) (car x)) (f 5)", LispRuntimeError, "(in function F)"),
    ("(no-such-function 3)", LispRuntimeError, "the function NO-SUCH-FUNCTION is undefined"),
    ("(+ 1 'a)", LispRuntimeError, "+: expected numbers"),
    ("(max 1 'a)", LispRuntimeError, "max: expected a number, found A"),
    ("(defun g (a b) a) (g 1)", LispRuntimeError, "invalid number of arguments calling G"),
    ("(list *unbound*)", LispRuntimeError, "the variable *UNBOUND* is unbound"),
    ("(error \"custom ~a\" 'message)", LispRuntimeError, "custom MESSAGE"),
    ("(ecase 3 (1 'a))", LispRuntimeError, "fell through ECASE"),
    ("(block b (return-from c 1))", LispProgramError, "return-from the unknown block C"),
    ("(let ((1 2)) 1)", LispProgramError, "expected a binding"),
    ("(tagbody a (go a))", LispProgramError, "tagbody/go is not supported"),
    ("(defmacro m () 1)", LispProgramError, "defmacro is not supported"),
    ("(defstruct point x) (point-x 5)", LispRuntimeError, "expected a POINT, found 5"),
    ("(defun car (x) x)", LispProgramError, "redefining the COMMON-LISP function CAR"),
    ("(setq t 1)", LispProgramError, "expected a variable"),
    ("(let ((pi 3)) pi)", LispProgramError, "the constant PI cannot be bound"),
    ("(throw 'nowhere 1)", LispRuntimeError, "no catch is active"),
    ("(let ((m (make-array '(2 2)))) (dotimes (j 3) (aref m 0 j)))", LispRuntimeError, "out of bounds"),
    ("(let ((m (make-array '(2 2))) (i 5)) (dotimes (j 2) (aref m i j)))", LispRuntimeError, "out of bounds"),
    ("(let ((v (vector 1 2)) (i 0)) (dotimes (j 1) (aref v i j)))", LispRuntimeError, "2 subscripts"),
    ("(let ((m (make-array '(2 2))) (i 0)) (dolist (j '(a)) (aref m i j)))", LispRuntimeError, "subscript"),
    ("(defun lost () (let (f) (block b (setq f (lambda () (return-from b 1)))) f)) (funcall (lost))",
     LispRuntimeError, "no longer active"),
]


@pytest.mark.parametrize(("text", "error", "message"), ERRORS)
def test_errors_are_typed_and_say_what_and_where(text: str, error: type, message: str) -> None:
    with pytest.raises(error) as info:
        run(text)
    assert message in str(info.value)
    assert str(info.value).startswith("test.lisp:1:")


def test_a_runtime_error_names_the_line_and_column_of_its_form() -> None:
    text = "(defun outer (x)\n  (let ((y (list x)))\n    (inner y)))\n(defun inner (l)\n  (+ (car l) 1))\n(outer 'a)"
    with pytest.raises(LispRuntimeError) as info:
        run(text)
    assert info.value.where == ("test.lisp", 5, 3)
    assert "(+ (CAR L) 1)" in str(info.value)


@pytest.mark.parametrize(("text", "where", "form"), [
    # every node of the compiled tree carries its own form's position: the innermost form is named
    ("(defun f (x)\n  (let ((y (car x)))\n    (list y)))\n(f 5)", (2, 12), "(CAR X)"),
    ("(defun f (x)\n  (list 1\n   (undefined-fn x)))\n(f 5)", (3, 4), "(UNDEFINED-FN X)"),
    ("(defun f (l)\n  (loop for x in l\n     sum (car x)))\n(f '(1 2))", (3, 10), "(CAR X)"),
])
def test_a_runtime_error_names_the_innermost_form(text: str, where: tuple[int, int], form: str) -> None:
    with pytest.raises(LispRuntimeError) as info:
        run(text)
    assert info.value.where == ("test.lisp", *where)
    assert str(info.value).endswith(f" in {form}")
