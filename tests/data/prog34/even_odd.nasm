; prog34: mutual recursion returning by rin, 12 deep.
.register n n0 n1 n2 n3 n4 n5 n6 n7 n8 n9 n10 n11 nil
.register ans even odd nil
.connection dec n n default nil
.memory dec n1 n0
.memory dec n2 n1
.memory dec n3 n2
.memory dec n4 n3
.memory dec n5 n4
.memory dec n6 n5
.memory dec n7 n6
.memory dec n8 n7
.memory dec n9 n8
.memory dec n10 n9
.memory dec n11 n10
.memory dec n0 nil
.register r0
.mov r0 n jmp
.stack 32
main:
    put n n11
    call ev
    halt
ev:
    put ans even
    mov jmp n
    rin
    recall dec
    call od
    ret
od:
    put ans odd
    mov jmp n
    rin
    recall dec
    call ev
    ret
