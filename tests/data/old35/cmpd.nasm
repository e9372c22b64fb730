; The 2019 NVM's test_cmpd (garrettkatz/nvm src/nvm/tests.py): cmp r0 r1, jie not taken then taken (cmpd).
; Expected final registers (2019 None is nil): r0 = A, r1 = C.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A B C D nil
.register r1 A B C D nil
start:  put r0 A    ;@
        put r1 B    ;@
        cmp r0 r1   ;@
        jeq eq1     ;@
        put r0 D    ;@
eq1:    put r0 C    ;@
        put r1 C    ;@
        cmp r0 r1   ;@
        jeq eq2     ;@
        put r0 B    ;@
eq2:    put r0 A    ;@
end:    halt        ;@
