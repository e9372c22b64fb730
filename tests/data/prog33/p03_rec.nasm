.register num n0 n1 n2 n3 n4 n5 n6 n7 n8 n9 n10 n11 n12 n13 n14 nil
.register acc n0 n1 n2 n3 n4 n5 n6 n7 n8 n9 n10 n11 n12 n13 n14 nil
.register r0
.connection dec num num default nil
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
.memory dec n12 n11
.memory dec n13 n12
.memory dec n14 n13
.memory dec n0 nil
.connection up acc acc default nil
.memory up n0 n1
.memory up n1 n2
.memory up n2 n3
.memory up n3 n4
.memory up n4 n5
.memory up n5 n6
.memory up n6 n7
.memory up n7 n8
.memory up n8 n9
.memory up n9 n10
.memory up n10 n11
.memory up n11 n12
.memory up n12 n13
.memory up n13 n14
.mov r0 num jmp
.stack 20
main:
    put num n14 | put acc n0
    call down
    halt
down:
    mov jmp num
    rin
    recall dec | recall up
    call down
    ret
