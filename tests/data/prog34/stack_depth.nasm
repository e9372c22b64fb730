; prog34: 8 pushes of one register to the .stack depth, then 8 pops.
.register r s0 s1 s2 s3 s4 s5 s6 s7 s8 s9
.connection nx r r
.memory nx s0 s1
.memory nx s1 s2
.memory nx s2 s3
.memory nx s3 s4
.memory nx s4 s5
.memory nx s5 s6
.memory nx s6 s7
.memory nx s7 s8
.memory nx s8 s9
.stack 8
main:
    put r s0
    push r
    recall nx
    push r
    recall nx
    push r
    recall nx
    push r
    recall nx
    push r
    recall nx
    push r
    recall nx
    push r
    recall nx
    push r
    recall nx
    pop r
    pop r
    pop r
    pop r
    pop r
    pop r
    pop r
    pop r
    halt
