; String comparison: two strings stored as arrays of characters in the heap, one
; character a cell, walked with `nxt` and compared character by character with `cmp` and
; `jne`. `same` ends as yes or no. The strings are "cat" (at h0 h1 h2) and "car" (at h3 h4
; h5). (examples/heap_list.nasm keeps a linked list: [value, link] cells.)
; `.program` presets e1 = h3, where string 1 ends. Final: same = no (they differ at the
; third character: t against r), c1 = t, ch = r.
.heap 12
.register ch c a t r nil
.register p1 h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 nil
.register p2 h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 nil
.register same yes no nil
.register c1 c a t r nil
.register e1 h0 h1 h2 h3 h4 h5 h6 h7 h8 h9 h10 h11 nil
.mov hp hv p1 p2
.mov hv ch c1
.program main main e1=h3

main:
    ; build "cat" in h0..h2 and "car" in h3..h5 (one cell per character)
    put hp h0 | put hv c
    mem
    put hp h1 | put hv a
    mem
    put hp h2 | put hv t
    mem
    put hp h3 | put hv c
    mem
    put hp h4 | put hv a
    mem
    put hp h5 | put hv r
    mem
    put p1 h0 | put p2 h3
    put same yes
loop:                      ; three characters each
    mov hp p1
    rem
    mov c1 hv
    mov hp p2
    rem
    mov ch hv
    cmp c1 ch
    jne differ
    mov hp p1
    nxt
    mov p1 hp
    mov hp p2
    nxt
    mov p2 hp
    cmp p1 e1              ; string 1 ends where string 2 begins (h3)
    jne loop
    halt
differ:
    put same no
    halt
