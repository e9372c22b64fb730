.register num n0 n1 n2 n3 n4 n5 n6 n7 n8 n9 nil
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
.memory dec n0 nil
.codec num random 24
main:
    put num n9
loop:
    recall dec
    cmp num nil
    jne loop
    halt
