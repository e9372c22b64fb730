; The 2019 NVM's test_subv (garrettkatz/nvm src/nvm/tests.py): nested subroutine calls by label (subv).
; Expected final registers (2019 None is nil): r0 = C.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A B C D nil
start:  call foo   ;@
        halt       ;@
foo:    put r0 A   ;@
        call bar   ;@
        put r0 B   ;@
        call bar   ;@
        put r0 C   ;@
        ret        ;@
bar:    put r0 D   ;@
        ret        ;@
