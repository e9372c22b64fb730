; prog34: a linked list of two-cell nodes built by alloc/mem and walked by nxt/rem to nil.
.heap 12
.register val x y z w nil
.register out x y z w nil
.register r0
.mov hv val out
.mov hp r0 hv
main:
    put val x
    call cons
    put val y
    call cons
    put val z
    call cons
    put val w
    call cons
    put hp nil
    mov hp r0
walk:
    rem
    mov out hv
    nxt
    rem
    cmp hv nil
    jeq done
    mov hp hv
    jmp walk
done:
    halt
cons:
    alloc
    mov hv val
    mem
    mov hv r0
    mov r0 hp
    alloc
    mem
    ret
