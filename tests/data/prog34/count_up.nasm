; prog34: a counter walked up a successor table by jmp/cmp/jne to a limit register.
.register c k0 k1 k2 k3 k4 k5 k6 k7 k8 k9 nil
.register lim k0 k1 k2 k3 k4 k5 k6 k7 k8 k9 nil
.connection inc1 c c default nil
.memory inc1 k0 k1
.memory inc1 k1 k2
.memory inc1 k2 k3
.memory inc1 k3 k4
.memory inc1 k4 k5
.memory inc1 k5 k6
.memory inc1 k6 k7
.memory inc1 k7 k8
.memory inc1 k8 k9
main:
    put c k0 | put lim k7
loop:
    recall inc1
    cmp c lim
    jne loop
    halt
