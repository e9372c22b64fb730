; Echo streamed input: `in r0` asks the environment for the next symbol and writes it into
; r0; the program copies each symbol into `out` (the outward direction) until it reads the
; end marker `eof`, counting the symbols in `n`.
; With input a b c eof: final r0 = eof, out = c, n = k3.
.register out a b c eof nil
.register r0 a b c eof nil
.register n k0 k1 k2 k3 k4 k5 nil
.register end eof
.connection count n n default nil
.memory count k0 k1
.memory count k1 k2
.memory count k2 k3
.memory count k3 k4
.memory count k4 k5
.mov out r0
.program main main n=k0   ; the default program: counting starts at k0

main:
    in r0
    cmp r0 end
    jeq stop
    mov out r0 | recall count
    jmp main
stop:
    halt
