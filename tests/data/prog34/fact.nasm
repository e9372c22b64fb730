; prog34: factorial-like recursion: push/pop of n round each call, an accumulator's successor table.
.register n n0 n1 n2 n3 n4 n5 nil
.register acc a0 a1 a2 a3 a4 a5 a6 a7 a8 a9 a10 a11 a12 a13 a14 a15 nil
.connection dec n n default nil
.memory dec n1 n0
.memory dec n2 n1
.memory dec n3 n2
.memory dec n4 n3
.memory dec n5 n4
.connection up acc acc default nil
.memory up a0 a1
.memory up a1 a2
.memory up a2 a3
.memory up a3 a4
.memory up a4 a5
.memory up a5 a6
.memory up a6 a7
.memory up a7 a8
.memory up a8 a9
.memory up a9 a10
.memory up a10 a11
.memory up a11 a12
.memory up a12 a13
.memory up a13 a14
.memory up a14 a15
.register r0
.mov r0 n jmp
.stack 16
main:
    put n n5 | put acc a0
    call fact
    halt
fact:
    cmp n n0
    jeq base
    push n
    recall dec
    call fact
    pop n
    recall up
    ret
base:
    put acc a1
    ret
