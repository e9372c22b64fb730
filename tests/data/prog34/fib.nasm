; prog34: two accumulators stepped through a successor table, a loop counter compared to a literal.
.register a f0 f1 f2 f3 f4 f5 f6 f7 f8 f9 f10 f11 f12 f13 f14 f15 f16 f17 f18 f19 f20 f21 f22 f23 f24 f25 f26 f27 f28 f29
.register b f0 f1 f2 f3 f4 f5 f6 f7 f8 f9 f10 f11 f12 f13 f14 f15 f16 f17 f18 f19 f20 f21 f22 f23 f24 f25 f26 f27 f28 f29
.register t f0 f1 f2 f3 f4 f5 f6 f7 f8 f9 f10 f11 f12 f13 f14 f15 f16 f17 f18 f19 f20 f21 f22 f23 f24 f25 f26 f27 f28 f29
.register cnt c0 c1 c2 c3 c4 c5 c6 c7 nil
.connection nextc cnt cnt default nil
.memory nextc c0 c1
.memory nextc c1 c2
.memory nextc c2 c3
.memory nextc c3 c4
.memory nextc c4 c5
.memory nextc c5 c6
.memory nextc c6 c7
.connection s1 t t default f0
.memory s1 f0 f1
.memory s1 f1 f2
.memory s1 f2 f3
.memory s1 f3 f4
.memory s1 f4 f5
.memory s1 f5 f6
.memory s1 f6 f7
.memory s1 f7 f8
.memory s1 f8 f9
.memory s1 f9 f10
.memory s1 f10 f11
.memory s1 f11 f12
.memory s1 f12 f13
.memory s1 f13 f14
.memory s1 f14 f15
.memory s1 f15 f16
.memory s1 f16 f17
.memory s1 f17 f18
.memory s1 f18 f19
.memory s1 f19 f20
.memory s1 f20 f21
.memory s1 f21 f22
.memory s1 f22 f23
.memory s1 f23 f24
.memory s1 f24 f25
.memory s1 f25 f26
.memory s1 f26 f27
.memory s1 f27 f28
.memory s1 f28 f29
.mov a b t
main:
    put a f0 | put b f1 | put cnt c0
loop:
    mov t a
    mov a b
    recall s1
    recall s1
    mov b t
    recall nextc
    cmp cnt c6
    jne loop
    halt
