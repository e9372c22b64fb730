; The 2019 NVM's test_dref (garrettkatz/nvm src/nvm/tests.py): ref r1 / drf r1 back to a frame, rem r0 there (dref).
; Expected final registers (2019 None is nil): r0 = A, r1 = X.
; `ref r1` / `drf r1` is `mov hv r1`, `ref` / `drf` (the heap files hp under hv's symbol).
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.heap 4
.register r0 A B nil
.register r1 X nil
.mov hv r0 r1
.program main start hp=h0
start:  put r0 A    ;@
        mov hv r0   ;@ mem r0
        mem
        put r1 X    ;@
        mov hv r1   ;@ ref r1
        ref
        nxt         ;@
        put r0 B    ;@
        mov hv r0   ;@ mem r0
        mem
        mov hv r1   ;@ drf r1
        drf
        rem         ;@ rem r0
        mov r0 hv
        halt        ;@
