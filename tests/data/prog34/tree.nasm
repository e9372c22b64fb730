; prog34: a tree of three-cell nodes on the heap walked depth first by recursion (leaf clears l and rr, so it is b(a, nil)).
.heap 24
.register val a b c d e nil
.register seen a b c d e nil
.register r0
.register l
.register rr
.mov hv val seen l rr
.mov hp r0 hv l rr jmp
.stack 16
main:
    put val c
    call leaf
    mov l r0
    put val e
    call leaf
    mov rr r0
    put val d
    call node
    mov rr r0
    put val a
    call leaf
    mov l r0
    put val b
    call node
    mov hp r0
    call visit
    halt
leaf:
    put l nil | put rr nil
node:
    alloc
    mov r0 hp | mov hv val
    mem
    alloc
    mov hv l
    mem
    alloc
    mov hv rr
    mem
    ret
visit:
    mov jmp hp
    rin
    push hp
    rem
    mov seen hv
    nxt
    rem
    mov hp hv
    call visit
    pop hp
    push hp
    nxt
    nxt
    rem
    mov hp hv
    call visit
    pop hp
    ret
