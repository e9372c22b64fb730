.register a p q r s
.register b p q r s
.register c p q r s
.register n m0 m1 m2 m3 m4 m5 m6 m7 m8 m9 m10
.connection tk n n
.memory tk m0 m1
.memory tk m1 m2
.memory tk m2 m3
.memory tk m3 m4
.memory tk m4 m5
.memory tk m5 m6
.memory tk m6 m7
.memory tk m7 m8
.memory tk m8 m9
.memory tk m9 m10
.mov a b c
main:
    put a p | put b q | put c r | put n m0
loop:
    mov a b | mov b c | mov c a | recall tk
    cmp n m9
    jne loop
    mov a b | mov b a
    halt
