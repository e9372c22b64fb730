; The 2019 NVM's test_dir_ptr (garrettkatz/nvm src/nvm/tests.py): a ring of frames 0 -> 1 -> 2 -> 0 by mref, walked by mdrf (dir_ptr).
; Expected final registers (2019 None is nil): r0 = X, r1 = P.
; 2019's mref/mdrf (a pointer to a pointer) has no instruction here: the link of each
; frame is kept in a plastic table keyed by hp (`link`: hp -> hq); mref r1 is
; `mov hq hp | recall ptr1` (save hp, go to r1's frame), `store link`, `mov hp hq`;
; mdrf is `recall link`, `mov hp hq`. Values: table m0 (hp -> r0), pointers: ptr1 (r1 -> hp).
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.heap 3
.register r0 X Y Z nil
.register r1 P nil
.register hq h0 h1 h2 nil
.mov hp hq
.connection m0 hp r0 plastic default nil
.connection ptr1 r1 hp plastic default nil
.connection link hp hq plastic default nil
.program main start hp=h0
start:  put r1 P            ;@
        put r0 X            ;@
        store m0            ;@ mem r0
        store ptr1          ;@ ref r1
        nxt                 ;@
        mov hq hp | recall ptr1   ;@ mref r1
        store link
        mov hp hq
        put r0 Y            ;@
        store m0            ;@ mem r0
        store ptr1          ;@ ref r1
        nxt                 ;@
        mov hq hp | recall ptr1   ;@ mref r1
        store link
        mov hp hq
        put r0 Z            ;@
        store m0            ;@
        store ptr1          ;@
        prv                 ;@
        prv                 ;@
        mov hq hp | recall ptr1   ;@ mref r1
        store link
        mov hp hq
        recall m0           ;@ rem r0
        recall link         ;@ mdrf
        mov hp hq
        recall m0           ;@
        recall link         ;@
        mov hp hq
        recall m0           ;@
        recall link         ;@
        mov hp hq
        recall m0           ;@
        halt                ;@
