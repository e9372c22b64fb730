; heap list reversal: build list of 5 nodes, reverse in place, walk it
.heap 16
.register val a b c d e nil
.register prev h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 nil
.register cur h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 nil
.register nx h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 nil
.register head h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 nil
.register seen a b c d e nil
.register cnt k0 k1 k2 k3 k4 k5 k6
.connection up cnt cnt
.memory up k0 k1
.memory up k1 k2
.memory up k2 k3
.memory up k3 k4
.memory up k4 k5
.memory up k5 k6
.mov hp hv head prev cur nx
.mov hv val seen
main:
    put head nil
    put val e
    call cons
    put val d
    call cons
    put val c
    call cons
    put val b
    call cons
    put val a
    call cons
    ; reverse: prev = nil, cur = head
    put prev nil
    mov cur head
rloop:
    cmp cur nil
    jeq rdone
    mov hp cur
    nxt
    rem
    mov nx hv
    mov hv prev
    mem
    mov prev cur
    mov cur nx
    jmp rloop
rdone:
    mov head prev
    put cnt k0
    mov cur head
wloop:
    cmp cur nil
    jeq wdone
    mov hp cur
    rem
    mov seen hv
    recall up
    nxt
    rem
    mov cur hv
    jmp wloop
wdone:
    halt
cons:
    alloc
    mov hv val
    mem
    mov nx hp
    alloc
    mov hv head
    mem
    mov head nx
    ret
