; The 2019 NVM's test_noop (garrettkatz/nvm src/nvm/tests.py): nop, then exit.
; Expected final registers (2019 None is nil): r0 = nil.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 nil
start:  nop     ;@
        halt    ;@
