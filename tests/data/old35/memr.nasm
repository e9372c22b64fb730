; The 2019 NVM's test_memr (garrettkatz/nvm src/nvm/tests.py): mem r0 / rem r0 round nxt and prv, then overwritten (memr).
; Expected final registers (2019 None is nil): r0 = C.
; 2019's `mem r0` / `rem r0` is `mov hv r0`, `mem` / `rem`, `mov r0 hv`; its memory frame
; starts at 0, here hp is preset to h0 (.program main ... hp=h0).
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.heap 4
.register r0 A B C D nil
.mov hv r0
.program main start hp=h0
start:  put r0 A    ;@
        mov hv r0   ;@ mem r0
        mem
        nxt         ;@
        put r0 B    ;@
        prv         ;@
        rem         ;@ rem r0
        mov r0 hv
overw:  put r0 C    ;@
        mov hv r0   ;@ mem r0
        mem
        nxt         ;@
        put r0 D    ;@
        prv         ;@
        rem         ;@ rem r0
        mov r0 hv
end:    halt        ;@
