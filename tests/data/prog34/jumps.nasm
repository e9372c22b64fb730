; prog34: every jump: jmp LABEL, jmp REG, call REG, jeq, jne, rin, cmp with a literal.
.register lab one two three done
.register r a b c nil
.register trace t0 t1 t2 t3 t4 t5 t6 t7 t8
.connection tk trace trace
.memory tk t0 t1
.memory tk t1 t2
.memory tk t2 t3
.memory tk t3 t4
.memory tk t4 t5
.memory tk t5 t6
.memory tk t6 t7
.memory tk t7 t8
.mov jmp r
main:
    put trace t0
    put lab one
    jmp lab
one:
    recall tk
    put lab two
    call lab
    put r a
    cmp r a
    jeq three
    halt
two:
    recall tk
    mov jmp r
    rin
    halt
three:
    recall tk
    cmp r b
    jne four
    halt
four:
    recall tk
    put lab done
    jmp lab
done:
    recall tk
    halt
