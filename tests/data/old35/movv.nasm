; The 2019 NVM's test_movv (garrettkatz/nvm src/nvm/tests.py): mov r0 A (movv) over a preset r0 = B.
; Expected final registers (2019 None is nil): r0 = A.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A B
.program main start r0=B
start:  put r0 A   ;@
        halt       ;@
