; The restacking procedure of the paper (Figure 6) in NVM assembly.
;
; Phase 1 (unstack_all): every tower, left to right, is unstacked top-down onto free ground
; spots; a tower's bottom block is already on the ground and stays where it is.
; Phase 2 (stack_all): for every goal tower k, the blocks goal[t_k], goal[goal[t_k]], ... are
; stacked bottom-up on top of goal[t_k] (which base a goal tower stands on does not matter).
;
; Registers: obj (blocks, bases, nil), loc (locations l<k>_<h>, nil), tar (poses), jnt (joint
; angles), r0 r1 jmp (general purpose). The machine (registers, connections, ik table) is
; declared in Python by neurovm.blocks.machine for a given number of bases.
; Routine arguments live in registers; comments say which.

main:
    put loc l0_0
    call unstack_all
    put obj t0
    call stack_all
    put tar rest
    recall ik                               ; back to the rest pose
    halt

; unstack_all(loc = ground location (k, 0)): unstack towers k, k+1, ...
unstack_all:
    mov jmp loc
    rin                                     ; loc is nil: right of the last tower
    push loc
    recall above                            ; loc <- (k, 1)
    recall obj_at                           ; obj <- block at (k, 1), or nil
    call unstack_from
    pop loc
    recall right_of
    call unstack_all
    ret

; unstack_from(obj = block above ground level, or nil): move it and everything above it to
; free ground spots, top-down
unstack_from:
    mov jmp obj
    rin
    push obj
    recall loc_of
    recall above
    recall obj_at                           ; obj <- the block above, or nil
    call unstack_from
    pop obj
    mov r0 obj | put loc l0_0
    call free_spot                          ; loc <- left-most free ground location
    mov obj r0
    call move
    ret

; free_spot(loc = ground location): loc <- first free ground location at or right of loc
free_spot:
    recall obj_at
    mov jmp obj
    rin                                     ; obj_at[loc] is nil: loc is free
    recall right_of
    call free_spot
    ret

; stack_all(obj = base t_k, or nil): build goal towers k, k+1, ...
stack_all:
    mov jmp obj
    rin
    push obj
    recall goal                             ; obj <- bottom block of goal tower k, or nil
    call stack_on
    pop obj
    recall next
    call stack_all
    ret

; stack_on(obj = block y, or nil): stack y's goal tower above y, bottom-up
stack_on:
    mov jmp obj
    rin
    mov r0 obj | recall goal                ; r0 <- y; obj <- x = goal[y]
    mov jmp obj
    rin                                     ; nothing goes on y
    mov obj r0                              ; obj <- y (x stays in jmp)
    recall loc_of                           ; loc <- loc_of[y]
    recall above | mov obj jmp              ; loc <- above y; obj <- x
    call move
    call stack_on                           ; obj is x again after move
    ret

; move(obj = block x, loc = destination): the pose sequence po to tc pc at x's location,
; then pc tc to po at the destination; updates obj_at and loc_of as it goes.
; Leaves obj = x, loc = r1 = destination, r0 = x.
move:
    recall loc_of | mov r1 loc              ; loc <- source; r1 <- destination
    recall po
    recall ik | recall to                   ; jnt <- ik[tar] while tar takes the next pose
    recall ik | recall tc
    recall ik | recall pc
    recall ik | mov r0 obj | put obj nil
    store obj_at | mov loc r1 | mov obj r0  ; obj_at[source] <- nil
    store obj_at | store loc_of | recall pc ; obj_at[dest] <- x; loc_of[x] <- dest
    recall ik | recall tc
    recall ik | recall to
    recall ik | recall po
    recall ik
    ret
