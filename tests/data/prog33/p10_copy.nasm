.heap 24
.register val a b c nil
.register head h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 h16 h17 h18 h19 h20 h21 h22 h23 nil
.register src h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 h16 h17 h18 h19 h20 h21 h22 h23 nil
.register tail h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 h16 h17 h18 h19 h20 h21 h22 h23 nil
.register nhead h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 h16 h17 h18 h19 h20 h21 h22 h23 nil
.register tmp h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 h12 h13 h14 h15 h16 h17 h18 h19 h20 h21 h22 h23 nil
.register v2 a b c nil
.register eqs yes no
.mov hp hv head src tail nhead tmp
.mov hv val v2
main:
    put head nil
    put val c
    call cons
    put val b
    call cons
    put val a
    call cons
    ; copy: iterate src, append new node at tail
    mov src head
    put nhead nil | put tail nil
copy:
    cmp src nil
    jeq copied
    mov hp src
    rem
    mov val hv
    alloc
    mov tmp hp
    mov hv val
    mem
    alloc
    put hv nil
    mem
    cmp tail nil
    jne link
    mov nhead tmp
    jmp adv
link:
    mov hp tail
    nxt
    mov hv tmp
    mem
adv:
    mov tail tmp
    mov hp src
    nxt
    rem
    mov src hv
    jmp copy
copied:
    ; compare walks
    put eqs yes
    mov src head
    mov tmp nhead
cmpl:
    cmp src nil
    jeq done
    mov hp src
    rem
    mov val hv
    mov hp tmp
    rem
    mov v2 hv
    cmp val v2
    jne bad
    mov hp src
    nxt
    rem
    mov src hv
    mov hp tmp
    nxt
    rem
    mov tmp hv
    jmp cmpl
bad:
    put eqs no
done:
    halt
cons:
    alloc
    mov hv val
    mem
    mov tmp hp
    alloc
    mov hv head
    mem
    mov head tmp
    ret
