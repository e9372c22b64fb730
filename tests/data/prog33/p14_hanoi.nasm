.register n n0 n1 n2 n3 n4
.register from A B C
.register to A B C
.register via A B C
.register t A B C
.register moves m0 m1 m2 m3 m4 m5 m6 m7 m8 m9 m10 m11 m12 m13 m14 m15 m16
.connection dec n n
.memory dec n1 n0
.memory dec n2 n1
.memory dec n3 n2
.memory dec n4 n3
.connection inc1 n n
.memory inc1 n0 n1
.memory inc1 n1 n2
.memory inc1 n2 n3
.memory inc1 n3 n4
.connection cnt moves moves
.memory cnt m0 m1
.memory cnt m1 m2
.memory cnt m2 m3
.memory cnt m3 m4
.memory cnt m4 m5
.memory cnt m5 m6
.memory cnt m6 m7
.memory cnt m7 m8
.memory cnt m8 m9
.memory cnt m9 m10
.memory cnt m10 m11
.memory cnt m11 m12
.memory cnt m12 m13
.memory cnt m13 m14
.memory cnt m14 m15
.memory cnt m15 m16
.register lastf A B C
.register lastt A B C
.mov from to via t lastf lastt
.stack 24
main:
    put n n4 | put from A | put to C | put via B | put moves m0
    call hanoi
    halt
hanoi:                  ; move n disks from -> to using via
    cmp n n0
    jeq hret
    recall dec
    ; hanoi(n-1, from, via, to)
    push to
    push via
    mov t to
    mov to via | mov via t
    call hanoi
    pop via
    pop to
    mov lastf from | mov lastt to | recall cnt
    ; hanoi(n-1, via, to, from)
    push from
    push via
    mov t from
    mov from via | mov via t
    call hanoi
    pop via
    pop from
    recall inc1
hret:
    ret
