;; Numbers and strings compared as SHOP2 compares them: facts, goals and satisfiers are
;; told apart by EQUAL, so 1, 1.0 and 1.0d0 are three values, and a string is not the
;; symbol of its name (Python's 1 == 1.0 and "A" == 'A' must not leak into the planner).
(in-package :shop2-user)
(defdomain eql
  ((:operator (!float ?x) ((call floatp ?x)) () ())
   (:operator (!int ?x) ((call integerp ?x)) () ())
   (:operator (!string ?x) ((call stringp ?x)) () ())
   (:operator (!yes ?x) () () ())
   (:operator (!no ?x) () () ())
   (:operator (!report ?x) () () ())
   (:operator (!del ?x) () ((g ?x)) ())
   (:operator (!add ?x) () () ((g ?x)))
   (:operator (!add-both) () () ((g 1) (g 1.0)))
   (:operator (!protect ?x) () () ((:protection (g ?x))))
   (:operator (!unprotect ?x) () ((:protection (g ?x))) ())
   ;; satisfiers: the first row is refused by the operator, the next one is taken
   (:method (pick-float) ((val ?x)) ((!float ?x)))
   (:method (pick-int) ((val ?x)) ((!int ?x)))
   (:method (pick-string) ((val ?x)) ((!string ?x)))
   ;; the satisfiers of BAGOF's and SETOF's goal, and SETOF's values
   (:method (collect-bag) ((bagof ?x (val ?x) ?all)) ((!report ?all)))
   (:method (collect-set) ((setof ?x (val2 ?x ?y) ?all)) ((!report ?all)))
   ;; a ground goal: the head's variables bound by a ground task ...
   (:method (ground ?v) yes ((g ?v)) ((!yes ?v)) no () ((!no ?v)))
   ;; ... a head that repeats its variable (not the planner's fast path) ...
   (:method (ground2 ?v ?v) yes ((g ?v)) ((!yes ?v)) no () ((!no ?v)))
   ;; ... and a literal in the precondition
   (:method (ground-lit) yes ((g 1.0)) ((!yes 1.0)) no () ((!no 1.0)))
   ;; a goal with a variable left: the fact's other argument compared
   (:method (index ?v) yes ((h ?y ?v)) ((!yes ?y)) no () ((!no ?v)))
   (:method (index-lit) yes ((h ?y 1.0)) ((!yes ?y)) no () ((!no 1.0)))
   ;; lists: a ground one, and a bound one beside a variable
   (:method (lists ?l) yes ((l ?l)) ((!yes ?l)) no () ((!no ?l)))
   (:method (lists2 ?l) yes ((l2 ?l ?z)) ((!yes ?z)) no () ((!no ?l)))
   (:method (lists3 ?v) yes ((l (?v ?w))) ((!yes ?w)) no () ((!no ?v)))
   ;; an axiom whose head holds a number
   (:- (one 1) ())
   (:method (axiom ?v) yes ((one ?v)) ((!yes ?v)) no () ((!no ?v)))
   ;; a method head holding a number
   (:method (mh 1) () ((!yes 1)))
   (:method (mh ?x) () ((!no ?x)))
   ;; ASSIGN and ASSIGN* of a variable already bound compare by EQUALP
   (:method (assign-one ?v) yes ((assign ?v 1.0)) ((!yes ?v)) no () ((!no ?v)))
   (:method (assign-each ?v) yes ((assign* ?v '(1.0))) ((!yes ?v)) no () ((!no ?v)))
   (:method (assign-each-string ?v) yes ((assign* ?v '("a"))) ((!yes ?v)) no () ((!no ?v)))
   ;; effects: deleting and adding an atom that is only EQUALP to a fact
   (:method (del-check) () ((!del 1.0) (ground 1)))
   (:method (add-del) () ((!add 1.0) (!del 1) (ground 1.0)))
   (:method (add-both-check) () ((!add-both) (ground 1) (ground 1.0)))
   ;; protections: deleting (g 1.0) leaves the protected (g 1); protecting (g 1.0) and (g 1)
   ;; counts two atoms, and unprotecting (g 1.0) leaves (g 1) protected
   (:method (prot) () ((!protect 1) (!del 1.0) (!report done)))
   (:method (unprot) () ((!protect 1.0) (!protect 1) (!unprotect 1.0) (!del 1) (!report done)))
   ;; SHOP2 drops every protection when an operator removes one that is not counted
   (:method (unprot-other) () ((!protect 1) (!unprotect 2) (!del 1) (!report done)))))
(defproblem dedup eql ((val 1) (val 1.0)) ((pick-float)))
(defproblem dedup2 eql ((val 1.0) (val 1)) ((pick-int)))
(defproblem dedup-double eql ((val 1.0d0) (val 1.0)) ((pick-float)))
(defproblem dedup-string eql ((val "A") (val a)) ((pick-string)))
(defproblem bagof eql ((val 1) (val 1.0) (val "A") (val a)) ((collect-bag)))
(defproblem setof eql ((val2 1 a) (val2 1.0 b) (val2 1 c) (val2 "A" d) (val2 a e)) ((collect-set)))
(defproblem ground eql ((g 1)) ((ground 1.0) (ground 1)))
(defproblem ground-double eql ((g 1.0)) ((ground 1.0d0) (ground 1.0)))
(defproblem ground-zero eql ((g 0.0)) ((ground -0.0) (ground 0.0)))
(defproblem ground-ratio eql ((g 1/2)) ((ground 0.5) (ground 1/2)))
(defproblem ground-string eql ((g abc) (g "xyz")) ((ground "ABC") (ground abc) (ground "xyz") (ground xyz)))
(defproblem ground2 eql ((g 1)) ((ground2 1.0 1.0) (ground2 1 1)))
(defproblem ground-lit eql ((g 1)) ((ground-lit)))
(defproblem index eql ((h a 1)) ((index 1.0) (index-lit) (index 1)))
(defproblem lists eql ((l (1 2)) (l2 (1 2) z)) ((lists (1.0 2)) (lists2 (1.0 2)) (lists3 1.0) (lists (1 2))
                                              (lists2 (1 2)) (lists3 1)))
(defproblem axiom eql () ((axiom 1.0) (axiom 1)))
(defproblem mh eql () ((mh 1.0) (mh 1)))
(defproblem assign eql () ((assign-one 1) (assign-each 1) (assign-each-string "A")))
(defproblem del-check eql ((g 1)) ((del-check)))
(defproblem add-del eql ((g 1)) ((add-del)))
(defproblem add-both eql () ((add-both-check)))
(defproblem prot eql ((g 1)) ((prot)))
(defproblem unprot eql ((g 1) (g 1.0)) ((unprot)))
(defproblem unprot-other eql ((g 1)) ((unprot-other)))
;; the reader: 4/2 is the integer 2 (a ratio in lowest terms), so the fact (g 4/2) is (g 2)
(defproblem ratio-int eql ((g 4/2)) ((ground 2) (ground 2.0) (ground 6/3)))
