; A linked list on the heap: `alloc` takes fresh cells, `mem` writes a cell at `hp`, `ref`
; remembers the cell a symbol lives in, `drf` finds it again, `nxt` steps to the next cell.
; Each node is two adjacent cells: [value, link]. The list x -> y -> z is built by pushing
; at the front, then walked from its head, copying the values into `out` one by one
; (o_x, o_y, o_z record the visit order).
; `ref` files every value's cell under the value itself; at the end `drf` finds y's node.
; Final: seen = z (the last value visited), visits = v3, hp = h2 (y's cell: drf), hv = y,
; head = h4 (x's node, the last pushed).
.heap 8
.register val x y z nil
.register head h0 h1 h2 h3 h4 h5 h6 h7 nil
.register seen x y z nil
.register visits v0 v1 v2 v3 nil
.connection tick visits visits default nil
.memory tick v0 v1
.memory tick v1 v2
.memory tick v2 v3
.register r0
.mov hp hv head r0
.mov hv val seen
.mov jmp hv

main:
    put head nil | put visits v0
    put val z
    call cons
    put val y
    call cons
    put val x
    call cons
    mov hp head
walk:                       ; hp: the current node's value cell
    rem
    mov seen hv | recall tick
    nxt
    rem                     ; hv <- the link cell: next node, or nil
    mov jmp hv
    cmp hv r0               ; r0 holds nil: the end of the list
    jeq done
    mov hp hv
    jmp walk
done:
    put hv y
    drf                     ; hp <- the cell y was filed under
    rem                     ; hv <- y again: the cell holds it
    halt

cons:                       ; head <- new node (val, head)
    alloc                   ; hp <- a fresh cell (value)
    mov hv val
    mem | ref               ; cell <- val; ref[val] <- the cell
    mov r0 hp               ; the node's address
    alloc                   ; the link cell, right after it
    mov hv head
    mem
    mov head r0
    put r0 nil
    ret
