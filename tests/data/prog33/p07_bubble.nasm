.register ix i0 i1 i2 i3 i4 i5
.register jx i0 i1 i2 i3 i4 i5
.register x v0 v1 v2 v3 v4 v5
.register y v0 v1 v2 v3 v4 v5
.register w v0 v1 v2 v3 v4 v5
.register flag clean dirty
.connection arr ix x plastic
.connection nexti ix ix
.connection nextj jx jx
.connection succ w w default v5
.mov ix jx
.mov x y w
.memory nexti i0 i1
.memory nextj i0 i1
.memory nexti i1 i2
.memory nextj i1 i2
.memory nexti i2 i3
.memory nextj i2 i3
.memory nexti i3 i4
.memory nextj i3 i4
.memory nexti i4 i5
.memory nextj i4 i5
.memory succ v0 v1
.memory succ v1 v2
.memory succ v2 v3
.memory succ v3 v4
.memory succ v4 v5
.memory arr i0 v3
.memory arr i1 v1
.memory arr i2 v4
.memory arr i3 v0
.memory arr i4 v2
.stack 8
main:
    put flag clean
    put ix i0
pass:
    mov jx ix
    recall nextj
    cmp jx i5
    jeq endpass
    recall arr          ; x = arr[ix]
    mov w x
    push ix
    mov ix jx
    recall arr          ; x = arr[jx]
    mov y x
    pop ix
    ; is w > y ?  walk w upward with succ until it equals y (then w<y) or reaches v5
    call less           ; flag2 in jmp: eq means w < y or w == y
    jeq noswap
    ; swap: arr[ix] = y ; arr[jx] = w
    mov x y
    store arr
    push ix
    mov ix jx
    mov x w
    store arr
    pop ix
    put flag dirty
noswap:
    recall nexti
    jmp pass
endpass:
    cmp flag clean
    jeq done
    put flag clean
    put ix i0
    jmp pass
done:
    halt
less:                 ; jmp <- eq iff w <= y (w walked up)
    push w
lloop:
    cmp w y
    jeq lyes
    cmp w v5
    jeq lno
    recall succ
    jmp lloop
lyes:
    pop w
    put jmp eq
    ret
lno:
    pop w
    put jmp ne
    ret
