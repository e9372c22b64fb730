; prog34: two labels on one address, a label on the appended halt, directives after code, tabs, both comments.
; header comment
main:
a.b:
	put r x	; tab separated
	jmp end.of.code   # hash comment
.register r x y nil
mid:    put r y
end.of.code:
.codec r 4
.program other mid
