; A loop with `jmp`: walk `num` down the chain n9 -> ... -> n0 -> nil, counting the steps
; in `cnt` (k0, k1, ...). No recursion: the stack stays at depth 0, so the loop's length is
; not bounded by `.stack` (here 1).
; Final: num = nil, cnt = k10, jmp = eq (the cmp that ends the loop), spt = 0.
.register num n0 n1 n2 n3 n4 n5 n6 n7 n8 n9 nil
.register cnt k0 k1 k2 k3 k4 k5 k6 k7 k8 k9 k10 nil
.register end nil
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
.connection up cnt cnt default nil
.memory up k0 k1
.memory up k1 k2
.memory up k2 k3
.memory up k3 k4
.memory up k4 k5
.memory up k5 k6
.memory up k6 k7
.memory up k7 k8
.memory up k8 k9
.memory up k9 k10
.stack 1

main:
    put num n9 | put cnt k0
loop:
    recall dec | recall up      ; num -= 1; cnt += 1
    cmp num end                 ; jmp <- eq when num is nil
    jne loop
    halt
