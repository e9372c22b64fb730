; Count `num` up its chain from n0 until the limit n5, which is marked at run time in the
; plastic `stop` table, and on the way count the odd numbers in `odd` (k0, k1, ...): `up`
; returns with `rin` when stop[num] is nil, `tally` returns early when num is even.
; Final: num = n5, odd = k2 (n1 and n3 counted), jmp = nil, r0 = nil; stop[n5] = nil.
.register num n0 n1 n2 n3 n4 n5 n6 n7
.register odd k0 k1 k2 k3 k4 nil
.register r0
.mov r0 jmp

.connection succ num num                   ; n_i -> n_(i+1); n7 has no successor
.memory succ n0 n1
.memory succ n1 n2
.memory succ n2 n3
.memory succ n3 n4
.memory succ n4 n5
.memory succ n5 n6
.memory succ n6 n7
.connection stop num jmp plastic default go  ; nil marks the limit
.connection parity num jmp default nil       ; yes for odd numbers
.memory parity n1 yes
.memory parity n3 yes
.memory parity n5 yes
.memory parity n7 yes
.connection next_k odd odd default nil
.memory next_k k0 k1
.memory next_k k1 k2
.memory next_k k2 k3
.memory next_k k3 k4

main:
    put num n5 | put jmp nil
    store stop                  ; stop[n5] <- nil
    put num n0 | put odd k0
    call up
    halt

up:                             ; while stop[num] is not nil: tally; num += 1
    recall stop
    rin
    push num
    call tally
    pop num
    recall succ
    call up
    ret

tally:                          ; if num is odd: odd += 1
    recall parity
    mov r0 jmp
    rin
    recall next_k
    ret
