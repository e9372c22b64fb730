; The 2019 NVM's test_subd (garrettkatz/nvm src/nvm/tests.py): subroutine calls through r1, preset to foo (subd).
; Expected final registers (2019 None is nil): r0 = C, r1 = bar.
; r1 holds labels (foo, bar), so its codec stays Hadamard (call r1 recalls ipt from it).
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A B C D nil
.register r1 foo bar nil
.program main start r1=foo
start:  call r1    ;@
        halt       ;@
foo:    put r0 A   ;@
        put r1 bar ;@
        call r1    ;@
        put r0 B   ;@
        call r1    ;@
        put r0 C   ;@
        ret        ;@
bar:    put r0 D   ;@
        ret        ;@
