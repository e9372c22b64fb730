; The 2019 NVM's test_cmpv (garrettkatz/nvm src/nvm/tests.py): cmp r0 with a symbol, jie taken and not taken (cmpv).
; Expected final registers (2019 None is nil): r0 = A.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A B C nil
start:  put r0 A  ;@
        cmp r0 B  ;@
        jeq eq1   ;@
        put r0 B  ;@
eq1:    put r0 C  ;@
        cmp r0 C  ;@
        jeq eq2   ;@
        put r0 B  ;@
eq2:    put r0 A  ;@
end:    halt      ;@
