; The 2019 NVM's test_memi (garrettkatz/nvm src/nvm/tests.py): memory and a pointer initialised before the run (memi).
; Expected final registers (2019 None is nil): r0 = p0, r1 = t2.
; 2019 memory holds one value per register per frame (frame 1: r0 = t1 and r1 = t2), so
; each register's memory is a plastic table keyed by hp (store = mem, recall = rem), and
; r0's pointers one keyed by r0 (store = ref r0, recall = drf r0); .memory initialises them.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.heap 2
.register r0 t0 t1 t2 p0 nil
.register r1 t0 t1 t2 p0 nil
.connection m0 hp r0 plastic default nil
.connection m1 hp r1 plastic default nil
.connection ptr0 r0 hp plastic default nil
.memory m0 h0 t0
.memory m0 h1 t1
.memory m1 h1 t2
.memory ptr0 p0 h1
.program main start r0=p0 hp=h0
start:  recall ptr0  ;@ drf r0
        recall m1    ;@ rem r1
        store m0     ;@ mem r0
        prv          ;@
        recall m0    ;@ rem r0
        put r0 p0    ;@
        put r1 t1    ;@
        recall ptr0  ;@ drf r0
        recall m1    ;@ rem r1
        halt         ;@
