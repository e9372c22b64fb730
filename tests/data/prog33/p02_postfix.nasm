; postfix evaluator over digits mod 8: input tokens d0..d7, plus, times, end
; uses the stack to hold operands; add by repeated increment, times by repeated add
.register tok d0 d1 d2 d3 d4 d5 d6 d7 plus minus end
.register a d0 d1 d2 d3 d4 d5 d6 d7
.register b d0 d1 d2 d3 d4 d5 d6 d7
.register res d0 d1 d2 d3 d4 d5 d6 d7
.register r0
.connection inc8 a a
.memory inc8 d0 d1
.memory inc8 d1 d2
.memory inc8 d2 d3
.memory inc8 d3 d4
.memory inc8 d4 d5
.memory inc8 d5 d6
.memory inc8 d6 d7
.memory inc8 d7 d0
.connection dec8 b b
.memory dec8 d1 d0
.memory dec8 d2 d1
.memory dec8 d3 d2
.memory dec8 d4 d3
.memory dec8 d5 d4
.memory dec8 d6 d5
.memory dec8 d7 d6
.memory dec8 d0 d7
.connection deca a a
.memory deca d0 d7
.memory deca d1 d0
.memory deca d2 d1
.memory deca d3 d2
.memory deca d4 d3
.memory deca d5 d4
.memory deca d6 d5
.memory deca d7 d6
.mov tok a b res r0
.stack 16
main:
    in tok
    cmp tok end
    jeq finish
    cmp tok plus
    jeq doplus
    cmp tok minus
    jeq dominus
    mov a tok
    push a
    jmp main
doplus:
    pop a
    mov b a
    pop a
    call add
    push a
    jmp main
dominus:
    pop a
    mov b a
    pop a
    call sub
    push a
    jmp main
add:
    cmp b d0
    jeq addend
    recall inc8 | recall dec8
    jmp add
addend:
    ret
sub:
    cmp b d0
    rin
    jeq subend
    recall deca | recall dec8
    jmp sub
subend:
    ret
finish:
    pop a
    mov res a
    halt
