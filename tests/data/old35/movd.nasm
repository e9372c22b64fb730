; The 2019 NVM's test_movd (garrettkatz/nvm src/nvm/tests.py): mov r0 A, then mov r1 r0 (movd).
; Expected final registers (2019 None is nil): r0 = A, r1 = A.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A nil
.register r1 A nil
.mov r0 r1
start:  put r0 A     ;@
        mov r1 r0    ;@
        halt         ;@
