; prog34: 25 symbols streamed by in, counted, to an end marker.
.register r0 i0 i1 i2 i3 i4 i5 i6 i7 i8 i9 i10 i11 i12 i13 i14 i15 i16 i17 i18 i19 end
.register last i0 i1 i2 i3 i4 i5 i6 i7 i8 i9 i10 i11 i12 i13 i14 i15 i16 i17 i18 i19 end
.register n c0 c1 c2 c3 c4 c5 c6 c7 c8 c9 c10 c11 c12 c13 c14 c15 c16 c17 c18 c19 c20 c21 c22 c23 c24 c25 c26 c27 c28 c29 nil
.connection cnt n n default nil
.memory cnt c0 c1
.memory cnt c1 c2
.memory cnt c2 c3
.memory cnt c3 c4
.memory cnt c4 c5
.memory cnt c5 c6
.memory cnt c6 c7
.memory cnt c7 c8
.memory cnt c8 c9
.memory cnt c9 c10
.memory cnt c10 c11
.memory cnt c11 c12
.memory cnt c12 c13
.memory cnt c13 c14
.memory cnt c14 c15
.memory cnt c15 c16
.memory cnt c16 c17
.memory cnt c17 c18
.memory cnt c18 c19
.memory cnt c19 c20
.memory cnt c20 c21
.memory cnt c21 c22
.memory cnt c22 c23
.memory cnt c23 c24
.memory cnt c24 c25
.memory cnt c25 c26
.memory cnt c26 c27
.memory cnt c27 c28
.memory cnt c28 c29
.mov last r0
.program main main n=c0
main:
    in r0
    cmp r0 end
    jeq stop
    mov last r0 | recall cnt
    jmp main
stop:
    halt
