; Two programs in one network, chosen at run time, each with its own start state.
; `swap` exchanges a and b through r0; `twice` applies `succ` to a twice.
; Run `swap` (a = p, b = q preset): final a = q, b = p.
; Run `twice` (a = p preset): final a = r, b = nil.
.register a p q r s nil
.register b p q r s nil
.register r0
.connection succ a a default nil
.memory succ p q
.memory succ q r
.memory succ r s
.mov a b r0
.program swap swap a=p b=q
.program twice twice a=p

swap:
    mov r0 a
    mov a b
    mov b r0
    halt

twice:
    recall succ
    recall succ
    halt
