.heap 10
.register w red green blue pink nil
.register cnt e0 e1 e2 e3 e4 e5
.register r0
.connection tk cnt cnt
.memory tk e0 e1
.memory tk e1 e2
.memory tk e2 e3
.memory tk e3 e4
.memory tk e4 e5
.mov hv w
.mov hp r0
main:
    put cnt e0
    alloc
    put hv red
    mem | ref
    alloc
    put hv green
    mem | ref
    alloc
    put hv blue
    mem | ref
    alloc
    put hv pink
    mem | ref
back:                 ; walk backwards from h3
    rem
    mov w hv | recall tk
    prv
    mov r0 hp
    cmp r0 nil
    jne back
    put hv green
    drf
    nxt
    rem
    mov w hv
    halt
