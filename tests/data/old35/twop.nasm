; The 2019 NVM's test_twop (garrettkatz/nvm src/nvm/tests.py): two programs in one network, each run from its start (twop).
; Expected final registers (2019 None is nil): one: r0 = A, r1 = X; two: r0 = B, r1 = Y.
; run each: neurovm run twop.nasm --program one / --program two
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A B nil
.register r1 X Y nil
.program one start1
.program two start2
start1: put r0 A   ;@
        put r1 X   ;@
        halt       ;@
start2: put r0 B   ;@
        put r1 Y   ;@
        halt       ;@
