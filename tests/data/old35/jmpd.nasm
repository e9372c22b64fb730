; The 2019 NVM's test_jmpd (garrettkatz/nvm src/nvm/tests.py): jmp r0 through a register holding the label end (jmpd).
; Expected final registers (2019 None is nil): r0 = end.
; r0 holds the label end, so its codec stays Hadamard (jmp r0 recalls ipt from it).
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 end A nil
start:  put r0 end  ;@
        jmp r0      ;@
        put r0 A    ;@
end:    halt        ;@
