"""The builtin functions, by family; the expected values are what SBCL 2.2.9 prints."""

from __future__ import annotations

import pytest
from lisp_run import run

from shop.lisp import LispMemoryLimit, LispRuntimeError

# (expression, what SBCL prints for it): strings and characters, format, printing,
# arrays, hash tables (with SBCL's order after remhash), equality, lists, sequences,
# numbers, types, streams.
SBCL_PRINTS = [
    ('(list (string-upcase "abc") (string-downcase "ABC") (string-capitalize "hello big world") (string-trim " " "  a b  ") (string-left-trim "x" "xxay") (string-right-trim \'(#\\z) "azz"))',
     '("ABC" "abc" "Hello Big World" "a b" "ay" "a")'),
    ('(list (string= "abc" "abc") (string= "abc" "ABC") (string-equal "abc" "ABC") (string< "abc" "abd") (string> "b" "a") (string/= "ab" "ac"))',
     '(T NIL T 2 0 1)'),
    ('(list (char "abc" 1) (schar "abc" 0) (char-code #\\A) (code-char 98) (char-upcase #\\a) (char-downcase #\\B) (char= #\\a #\\a) (char< #\\a #\\b) (char-equal #\\a #\\A))',
     '(#\\b #\\a 65 #\\b #\\A #\\b T T T)'),
    ('(list (alpha-char-p #\\a) (digit-char-p #\\7) (digit-char-p #\\a) (digit-char-p #\\a 16) (upper-case-p #\\A) (lower-case-p #\\A) (alphanumericp #\\-) (digit-char 7))',
     '(T 7 NIL 10 T NIL NIL #\\7)'),
    ('(list (length "hello") (subseq "hello" 1 3) (subseq "hello" 2) (concatenate \'string "ab" "cd" "e") (reverse "abc") (copy-seq "xy") (position #\\l "hello") (find #\\z "hello") (count #\\l "hello"))',
     '(5 "el" "llo" "abcde" "cba" "xy" 2 NIL 2)'),
    ('(list (string \'sym) (string #\\c) (symbol-name \'abc) (symbol-name :key) (string "s") (prin1-to-string "q") (princ-to-string "q") (write-to-string \'(1 "a" #\\b)))',
     '("SYM" "c" "ABC" "KEY" "s" "\\"q\\"" "q" "(1 \\"a\\" #\\\\b)")'),
    ('(multiple-value-list (parse-integer "  42  "))',
     '(42 6)'),
    ('(multiple-value-list (parse-integer "-17abc" :junk-allowed t))',
     '(-17 3)'),
    ('(list (format nil "~a|~s" "str" "str") (format nil "~a ~s" #\\x #\\x) (format nil "~a ~s" \'sym :kw) (format nil "~d ~5d ~5,\'0d ~:d ~@d" 42 42 42 1234567 5))',
     '("str|\\"str\\"" "x #\\\\x" "SYM :KW" "42    42 00042 1,234,567 +5")'),
    ('(list (format nil "~b ~o ~x ~8,\'0b" 5 8 255 5) (format nil "~r ~:r ~@r" 12 3 1994) (format nil "~2r ~16r" 10 255))',
     '("101 10 FF 00000101" "twelve third MCMXCIV" "1010 FF")'),
    ('(list (format nil "~,2f|~f|~,0f|~5,1f|~@f" 3.14159 1.5 2.5 3.14159 2.0) (format nil "~$ ~$" 3.14159 2) (format nil "~e" 12345.0))',
     '("3.14|1.5|3.|  3.1|+2.0" "3.14 2.00" "1.2345e+4")'),
    ('(list (format nil "~{~a~^, ~}" \'(1 2 3)) (format nil "~:{<~a ~a>~}" \'((1 2) (3 4))) (format nil "~@{~a~^,~}" 1 2 3) (format nil "~{~a~}" nil))',
     '("1, 2, 3" "<1 2><3 4>" "1,2,3" "")'),
    ('(list (format nil "~[zero~;one~;two~]" 1) (format nil "~[zero~;one~:;many~]" 7) (format nil "~:[no~;yes~]" nil) (format nil "~@[x=~a~]" 5) (format nil "~@[x=~a~]" nil))',
     '("one" "many" "no" "x=5" "")'),
    ('(list (format nil "~(~a~)" "HeLLo World") (format nil "~:(~a~)" "hello world") (format nil "~@(~a~)" "hello world") (format nil "~:@(~a~)" "hello"))',
     '("hello world" "Hello World" "Hello world" "HELLO")'),
    ('(list (format nil "~d item~:p" 1) (format nil "~d item~:p" 2) (format nil "~d pon~:@p" 2) (format nil "~a ~* ~a" 1 2 3) (format nil "~a ~:* ~a" 1) (format nil "~~ ~%x"))',
     '("1 item" "2 items" "2 ponies" "1  3" "1  1" "~ \nx")'),
    ('(list (format nil "~a" nil) (format nil "~:a" nil) (format nil "~a" \'(1 (2 "x") #\\c 1.5 1.5d0 1/2)) (format nil "~s" \'(1 (2 "x") #\\c)) (format nil "~a" \'\'x))',
     '("NIL" "()" "(1 (2 x) c 1.5 1.5d0 1/2)" "(1 (2 \\"x\\") #\\\\c)" "\'X")'),
    ('(list (format nil "~a" 1.0e7) (format nil "~a" 1.0e-4) (format nil "~a" 12345678.0) (format nil "~a" 123456.7) 1d100 1.5d-10 (sqrt 2) (sqrt 2d0) (/ 1 3.0) (* 1/3 3.0))',
     '("1.0e7" "1.0e-4" "1.2345678e7" "123456.7" 1.0d100 1.5d-10 1.4142135 1.4142135623730951d0 0.33333334 1.0)'),
    ("(list (make-array 3 :initial-element 'x) (make-array '(2 2) :initial-contents '((1 2) (3 4))) (vector 1 2 3) (make-array 0) (make-array 2 :element-type 'fixnum))",
     '(#(X X X) #2A((1 2) (3 4)) #(1 2 3) #() #(0 0))'),
    ("(let ((a (make-array '(2 3) :initial-element 0))) (setf (aref a 1 2) 5) (list a (array-dimensions a) (array-dimension a 1) (array-rank a) (array-total-size a) (row-major-aref a 5) (arrayp a) (vectorp a)))",
     '(#2A((0 0 0) (0 0 5)) (2 3) 3 2 6 5 T NIL)'),
    ('(let ((v (make-array 5 :fill-pointer 2 :initial-element 0))) (vector-push 9 v) (list v (length v) (fill-pointer v) (vector-pop v) v))',
     '(#(0 0) 3 3 9 #(0 0))'),
    ("(let ((v (vector 3 1 2))) (list (sort v #'<) (length v) (elt v 0) (reverse v) (map 'vector #'1+ v) (map 'list #'1+ v) (coerce v 'list) (coerce '(1 2) 'vector)))",
     '(#(1 2 3) 3 1 #(3 2 1) #(2 3 4) (2 3 4) (1 2 3) #(1 2))'),
    ('(let ((h (make-hash-table :test \'equal))) (setf (gethash "a" h) 1 (gethash \'(1 2) h) 2) (list (gethash "a" h) (gethash (list 1 2) h) (hash-table-count h) (hash-table-test h) (remhash "a" h) (remhash "a" h) (hash-table-count h)))',
     '(1 2 2 EQUAL T NIL 1)'),
    ("(let ((h (make-hash-table))) (dotimes (i 6) (setf (gethash i h) (* i i))) (remhash 1 h) (remhash 3 h) (setf (gethash 10 h) 'x (gethash 11 h) 'y (gethash 12 h) 'z) (let (r) (maphash (lambda (k v) (push (cons k v) r)) h) (nreverse r)))",
     '((0 . 0) (11 . Y) (2 . 4) (10 . X) (4 . 16) (5 . 25) (12 . Z))'),
    ('(let ((h (make-hash-table :test \'equalp))) (setf (gethash "Abc" h) 1 (gethash 1 h) \'one) (list (gethash "aBC" h) (gethash 1.0 h) (multiple-value-list (gethash \'zzz h \'default))))',
     '(1 ONE (DEFAULT NIL))'),
    ("(let ((h (make-hash-table))) (setf (gethash 'a h) 1) (clrhash h) (list (hash-table-count h) (hash-table-p h) (hash-table-p 'a)))",
     '(0 T NIL)'),
    ('(list (eq \'a \'a) (eq 1 1) (eql 1 1.0) (eql 1.0 1.0) (eql 0.0 -0.0) (equal \'(1 (2)) \'(1 (2))) (equal "a" "a") (equal "a" "A") (equalp "a" "A") (equalp 1 1.0) (equalp \'(1 "X") \'(1.0 "x")) (eql #\\a #\\a) (equal 1/2 1/2))',
     '(T T NIL T NIL T T NIL T T T T T)'),
    ('(list (member 2 \'(1 2 3)) (member \'(1) \'((1) (2)) :test #\'equal) (member 5 \'(1 2)) (assoc \'b \'((a . 1) (b . 2))) (rassoc 2 \'((a . 1) (b . 2))) (assoc "b" \'(("a" . 1) ("b" . 2)) :test #\'string=))',
     '((2 3) ((1) (2)) NIL (B . 2) (B . 2) ("b" . 2))'),
    ("(list (remove 1 '(1 2 1 3)) (remove 1 '(1 2 1 3) :count 1) (remove 1 '(1 2 1 3) :from-end t :count 1) (remove-if #'evenp '(1 2 3 4)) (remove-if-not #'evenp '(1 2 3 4)) (delete 'a (list 'a 'b 'a)))",
     '((2 3) (2 1 3) (1 2 3) (1 3) (2 4) (B))'),
    ("(list (remove-duplicates '(1 2 1 3 2)) (remove-duplicates '(1 2 1 3 2) :from-end t) (remove-duplicates '((a 1) (b 2) (a 3)) :key #'car) (union '(1 2 3) '(2 4)) (intersection '(1 2 3) '(2 3 4)) (set-difference '(1 2 3 4) '(2)) (subsetp '(1 2) '(3 2 1)))",
     '((1 3 2) (1 2 3) ((B 2) (A 3)) (3 1 2 4) (3 2) (4 3 1) T)'),
    ("(list (position 2 '(1 2 3 2)) (position 2 '(1 2 3 2) :from-end t) (position-if #'oddp '(2 4 5)) (find 5 '(1 2)) (find-if #'evenp '(1 2 3)) (count 2 '(1 2 2)) (count-if #'oddp '(1 2 3)) (search '(2 3) '(1 2 3 4)))",
     '(1 3 2 NIL 2 2 2 1)'),
    ("(list (reduce #'+ '(1 2 3)) (reduce #'- '(1 2 3) :from-end t) (reduce #'+ nil) (reduce #'list '(1 2 3) :initial-value 0) (reduce #'max '(3 9 2) :key #'-) (reduce #'+ '(1 2 3 4) :start 1 :end 3))",
     '(6 2 0 (((0 1) 2) 3) -2 5)'),
    ('(list (sort (list 3 1 2) #\'<) (sort (list "b" "a" "c") #\'string<) (stable-sort (list \'(1 a) \'(0 b) \'(1 c)) #\'< :key #\'car) (sort (list 3 1 2) #\'>))',
     '((1 2 3) ("a" "b" "c") ((0 B) (1 A) (1 C)) (3 2 1))'),
    ("(list (last '(1 2 3)) (last '(1 2 3) 2) (butlast '(1 2 3)) (butlast '(1 2 3) 2) (nthcdr 1 '(1 2 3)) (nth 5 '(1 2)) (list-length '(1 2 3)) (endp nil) (copy-tree '((1 2) (3))))",
     '((3) (2 3) (1 2) (1) (2 3) NIL 3 T ((1 2) (3)))'),
    ("(list (append '(1) '(2 3) nil '(4)) (append) (append '(1) 2) (nconc (list 1 2) (list 3)) (revappend '(1 2) '(3)) (nreverse (list 1 2 3)) (reverse '(1 2 3)))",
     '((1 2 3 4) NIL (1 . 2) (1 2 3) (2 1 3) (3 2 1) (3 2 1))'),
    ("(list (mapcar #'+ '(1 2) '(10 20 30)) (mapcan (lambda (x) (list x x)) '(1 2)) (maplist #'identity '(1 2 3)) (mapc #'identity '(1 2)) (mapcar #'list '(a b) '(1 2)))",
     '((11 22) (1 1 2 2) ((1 2 3) (2 3) (3)) (1 2) ((A 1) (B 2)))'),
    ("(list (some #'evenp '(1 2)) (every #'evenp '(2 4)) (notany #'evenp '(1 3)) (notevery #'evenp '(2 3)) (some #'+ '(1) '(2)))",
     '(T T T T 3)'),
    ("(list (subst 'x 'a '(a (b a))) (sublis '((a . 1) (b . 2)) '(a (b c))) (acons 'k 'v nil) (pairlis '(a b) '(1 2)) (adjoin 1 '(1 2)) (adjoin 3 '(1 2)) (getf '(:a 1 :b 2) :b) (getf '(:a 1) :z 'default))",
     '((X (B X)) (1 (2 C)) ((K . V)) ((B . 2) (A . 1)) (1 2) (3 1 2) 2 DEFAULT)'),
    ('(list (fill (list 1 2 3) 0) (fill (vector 1 2 3) \'x :start 1) (substitute \'x 1 \'(1 2 1)) (substitute-if 0 #\'oddp \'(1 2 3)) (concatenate \'list \'(1) #(2 3)) (map \'string #\'char-upcase "abc"))',
     '((0 0 0) #(1 X X) (X 2 X) (0 2 0) (1 2 3) "ABC")'),
    ('(list (floor 7 2) (floor -7 2) (ceiling 7 2) (truncate -7 2) (round 5 2) (round 7 2) (mod -7 2) (rem -7 2) (mod 7.5 2) (floor 1.5) (round 2.5) (round 3.5) (ffloor 7.5))',
     '(3 -4 4 -3 2 4 1 -1 1.5 1 2 4 7.0)'),
    ('(list (gcd 12 18) (lcm 4 6) (isqrt 17) (ash 1 10) (ash -8 -1) (logand 12 10) (logior 12 10) (logxor 12 10) (lognot 5) (logbitp 1 2) (integer-length 255) (evenp 4) (oddp 4))',
     '(6 12 4 1024 -4 8 14 6 -6 T 8 T NIL)'),
    ("(list (abs -1/2) (abs -2.5) (signum -3) (signum 2.5) (numerator 6/4) (denominator 6/4) (rational 0.5) (float 1/3) (float 1/3 1d0) (float 2) (coerce 1 'float) (coerce 1/2 'double-float))",
     '(1/2 2.5 -1 1.0 3 2 1/2 0.33333334 0.3333333333333333d0 2.0 1.0 0.5d0)'),
    ('(list (expt 2 10) (expt 2 -2) (expt 2.0 3) (expt 2 0.5) (expt 1/2 3) (sqrt 16) (exp 0) (log 1) (log 8 2) (sin 0) (cos 0) (atan 1 1) (max 1 2.0) (min 1 1.0) (max 3 1/2))',
     '(1024 1/4 8.0 1.4142135 1/8 4.0 1.0 0.0 3.0 0.0 1.0 0.7853982 2.0 1 3)'),
    ('(list (+) (*) (+ 1/2 1/2) (- 5) (/ 2) (/ 6 3) (/ 1 3) (* 1.5 2) (+ 1 2.0) (+ 1/2 0.5d0) (1+ 1/2) (1- 0.5) (= 1 1.0) (/= 1 2 1) (< 1 2 3) (<= 1 1 2) (> 3 2 2) (zerop 0.0) (plusp -1) (minusp -1))',
     '(0 1 1 -5 1/2 2 1/3 3.0 3.0 1.0d0 3/2 -0.5 T NIL T T NIL T NIL T)'),
    ('(list (typep 1 \'integer) (typep 1 \'fixnum) (typep 1.5 \'float) (typep \'a \'symbol) (typep nil \'list) (typep "s" \'string) (typep 3 \'(integer 0 5)) (typep 7 \'(or string (integer 6 8))) (typep :k \'keyword) (typep #\\a \'character))',
     '(T T T T T T T T T T)'),
    ("(list (type-of 'a) (type-of 1.5) (type-of 1.5d0) (type-of 1/2) (type-of (list 1)) (type-of nil) (type-of (make-hash-table)) (type-of #\\a))",
     '(SYMBOL SINGLE-FLOAT DOUBLE-FLOAT RATIO CONS NULL HASH-TABLE STANDARD-CHAR)'),
    ('(list (symbolp \'a) (symbolp nil) (symbolp "a") (keywordp :a) (stringp "a") (characterp #\\a) (numberp 1/2) (integerp 1.0) (rationalp 1/2) (floatp 1.0) (functionp \'car) (consp nil) (listp nil) (atom 1) (null nil))',
     '(T T NIL T T T T NIL T T NIL NIL T T T)'),
    ("(list (identity 3) (funcall (constantly 5) 1 2) (values 1 2) (multiple-value-list (values-list '(1 2))) (symbolp (gensym)) (boundp 'no-such-var))",
     '(3 5 1 (1 2) T NIL)'),
    ('(let ((s (make-string-output-stream))) (format s "a~a" 1) (write-string "b" s) (princ \'c s) (get-output-stream-string s))',
     '"a1bC"'),
    ('(with-output-to-string (s) (format s "x=~a" 1) (terpri s) (prin1 "q" s))',
     '"x=1\n\\"q\\""'),
    ("(list (copy-list '(1 2 . 3)) (list* 1 2 '(3)) (make-list 3 :initial-element 'z) (cons 1 2) (list 1 (cons 2 3)))",
     '((1 2 . 3) (1 2 3) (Z Z Z) (1 . 2) (1 (2 . 3)))'),
]


@pytest.mark.parametrize(("text", "expected"), SBCL_PRINTS)
def test_builtin_prints_what_sbcl_prints(text: str, expected: str) -> None:
    assert run(text) == expected


def test_format_fresh_line_and_newline_directives() -> None:
    assert run('(format nil "a~&b~&")') == '"a\nb\n"'
    assert run('(format nil "~a~%~a" 1 2)') == '"1\n2"'
    assert run('(format nil "x~\n   y")') == '"xy"'


ERRORS = [
    ("(/ 1 0)", "division by zero"),
    ("(floor 1 0)", "division by zero"),
    ("(sqrt -1)", "outside the real domain"),
    ("(log 0)", "no real logarithm"),
    ("(* 1e30 1e30)", "floating-point overflow"),
    ("(float (expt 10 50))", "too large to be represented as a single-float"),
    ("(gethash 1 '(a))", "gethash: expected a hash table"),
    ("(aref (make-array 2) 5)", "out of bounds"),
    ("(char \"abc\" 9)", "out of bounds"),
    ("(nth -1 '(1))", "non-negative integer"),
    ("(length '(1 . 2))", "proper list"),
    ("(make-hash-table :test 'string=)", "expected a :test of EQ, EQL, EQUAL or EQUALP"),
    ("(format nil \"~a ~a\" 1)", "not enough arguments"),
    ("(member 1 '(1) :bogus 2)", "unknown keyword argument :BOGUS"),
    ("(funcall 'no-such-fn)", "the function NO-SUCH-FN is undefined"),
    ("(funcall 3)", "expected a function"),
    ("(elt '(1 2) 5)", "out of bounds"),
]


@pytest.mark.parametrize(("text", "message"), ERRORS)
def test_builtin_errors_say_what_was_expected(text: str, message: str) -> None:
    with pytest.raises(LispRuntimeError) as info:
        run(text)
    assert message in str(info.value)


def test_huge_integers_are_refused_before_they_are_computed() -> None:
    with pytest.raises(LispMemoryLimit):
        run("(expt 7 100000000)")
    with pytest.raises(LispMemoryLimit):
        run("(ash 1 100000000)")
    with pytest.raises(LispMemoryLimit):
        run("(let ((x (expt 2 4000000))) (* x x x))")
