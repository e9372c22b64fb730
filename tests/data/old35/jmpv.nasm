; The 2019 NVM's test_jmpv (garrettkatz/nvm src/nvm/tests.py): jmp end past a mov (jmpv).
; Expected final registers (2019 None is nil): r0 = nil.
; A line marked ;@ begins one 2019 instruction (tests/test_old35.py maps the trace).
.register r0 A nil
start:  jmp end   ;@
        put r0 A  ;@
end:    halt      ;@
