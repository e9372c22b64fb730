; prog34: heap cells filed by ref and read back by drf, rem, nxt and prv (Katz 2019 style).
.heap 10
.register val p q r s t nil
.register out p q r s t nil
.mov hv val out
main:
    alloc
    put hv p
    mem | ref
    alloc
    put hv q
    mem | ref
    alloc
    put hv r
    mem | ref
    alloc
    put hv s
    mem | ref
    put hv q
    drf
    rem
    mov out hv
    prv
    rem
    mov out hv
    put hv s
    drf
    nxt
    rem
    halt
