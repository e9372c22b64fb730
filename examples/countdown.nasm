; Count down from n3 to n0 by recursion, branching with `rin` on the flag register.
.register num n0 n1 n2 n3 nil
.connection dec num num default nil   ; dec[n_k] = n_{k-1}, dec[n0] = nil
.memory dec n1 n0
.memory dec n2 n1
.memory dec n3 n2
.register r0
.mov r0 num jmp

main:
    put num n3
    call down
    halt

down:                 ; while num is not nil: num <- dec[num]
    mov jmp num
    rin
    recall dec
    call down
    ret
