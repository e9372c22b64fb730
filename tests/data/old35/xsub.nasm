; The 2019 NVM's test_xsub (garrettkatz/nvm src/nvm/tests.py): a call from program one into a routine of program two (xsub).
; Expected final registers (2019 None is nil): one: r0 = C, r1 = nil.
; program two (2019: `exit`, then sub2) is the code from the label two; its routine
; sub2 is called from program one.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A B C nil
.register r1 nil
.program one start1
.program two two
start1: put r0 A   ;@
        call sub2  ;@
        put r0 C   ;@
        halt       ;@
two:    halt
sub2:   put r0 B   ;@
        ret        ;@
