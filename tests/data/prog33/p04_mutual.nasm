.register num n0 n1 n2 n3 n4 n5 n6 n7 n8 n9 n10 n11 n12 n13 n14 nil
.register par even odd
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
.stack 20
.program main main num=n11
.program seven main num=n7
main:
    call iseven
    halt
iseven:
    cmp num n0
    jne ev1
    put par even
    ret
ev1:
    recall dec
    call isodd
    ret
isodd:
    cmp num n0
    jne od1
    put par odd
    ret
od1:
    recall dec
    call iseven
    ret
