.register sym a b end
.register st even odd
.register verdict yes no none
.register cnt z0 z1 z2 z3 z4 z5 z6 z7 z8 z9 z10
.connection tick cnt cnt
.memory tick z0 z1
.memory tick z1 z2
.memory tick z2 z3
.memory tick z3 z4
.memory tick z4 z5
.memory tick z5 z6
.memory tick z6 z7
.memory tick z7 z8
.memory tick z8 z9
.memory tick z9 z10
.register last a b end
.mov sym last
main:
    put st even | put verdict none | put cnt z0
loop:
    in sym
    cmp sym end
    jeq fin
    mov last sym | recall tick
    cmp sym a
    jne loop
    cmp st even
    jeq toodd
    put st even
    jmp loop
toodd:
    put st odd
    jmp loop
fin:
    cmp st even
    jne rej
    cmp last b
    jne rej
    put verdict yes
    halt
rej:
    put verdict no
    halt
