; A linked list in heap memory (paper Figure 2): nodes a2 -> a0 -> a3 -> a1 -> nil holding
; w x y z. `walk` copies the values in list order into a heap array (pointer pt, C_inc);
; `reverse` re-points every `next` link in place; a second walk copies the reversed list.
; Final: heap m0..m7 = w x y z z y x w, pt = m8, cur = nil, prv = a1 (the new head),
; nxt = nil, val = w, r0 = nil, jmp = nil; next = {a1: a3, a3: a0, a0: a2, a2: nil}.
.register cur a0 a1 a2 a3 nil        ; the node being visited
.register nxt a0 a1 a2 a3 nil        ; its successor
.register prv a0 a1 a2 a3 nil        ; its predecessor while reversing
.register val w x y z nil            ; node values
.register pt m0 m1 m2 m3 m4 m5 m6 m7 m8 nil   ; heap array pointer
.register r0                         ; general purpose
.mov r0 cur nxt prv jmp

.connection next cur nxt plastic default nil   ; the list's links, rewritten by `reverse`
.memory next a2 a0
.memory next a0 a3
.memory next a3 a1
.connection item cur val default nil           ; node values
.memory item a2 w
.memory item a0 x
.memory item a3 y
.memory item a1 z
.connection heap pt val plastic default nil    ; C_{pt,r}: heap read/write at pt
.connection inc_pt pt pt default nil           ; C_inc: pointer increment
.memory inc_pt m0 m1
.memory inc_pt m1 m2
.memory inc_pt m2 m3
.memory inc_pt m3 m4
.memory inc_pt m4 m5
.memory inc_pt m5 m6
.memory inc_pt m6 m7
.memory inc_pt m7 m8

main:
    put pt m0 | put cur a2
    call walk                   ; heap m0..m3 = w x y z
    put cur a2 | put prv nil
    call reverse                ; prv = a1, the old tail
    mov cur prv
    call walk                   ; heap m4..m7 = z y x w
    halt

walk:                           ; for cur in list: heap[pt] = item[cur]; pt += 1
    mov jmp cur
    rin
    recall item
    store heap | recall next    ; heap[pt] <- val; nxt <- next[cur]
    recall inc_pt | mov cur nxt
    call walk
    ret

reverse:                        ; for cur in list: next[cur] = prv; prv = cur
    mov jmp cur
    rin
    recall next
    mov r0 nxt | mov nxt prv    ; keep the successor; the new link in nxt
    store next | mov prv cur    ; next[cur] <- prv (old values: store sees nxt = prv)
    mov cur r0
    call reverse
    ret
