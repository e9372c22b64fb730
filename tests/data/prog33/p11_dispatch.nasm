.register pc a0 a1 a2 a3 a4 a5 a6 a7 a8
.register op opinc opdbl opneg opend
.register code
.register x z0 z1 z2 z3 z4 z5 z6 z7
.connection prog pc op
.memory prog a0 opinc
.memory prog a1 opinc
.memory prog a2 opdbl
.memory prog a3 opneg
.memory prog a4 opinc
.memory prog a5 opdbl
.memory prog a6 opend
.connection nextpc pc pc
.memory nextpc a0 a1
.memory nextpc a1 a2
.memory nextpc a2 a3
.memory nextpc a3 a4
.memory nextpc a4 a5
.memory nextpc a5 a6
.memory nextpc a6 a7
.memory nextpc a7 a8
.connection handler op code
.memory handler opinc opinc_h
.memory handler opdbl opdbl_h
.memory handler opneg opneg_h
.memory handler opend opend_h
.connection incx x x
.memory incx z0 z1
.memory incx z1 z2
.memory incx z2 z3
.memory incx z3 z4
.memory incx z4 z5
.memory incx z5 z6
.memory incx z6 z7
.memory incx z7 z0
.connection dblx x x
.memory dblx z0 z0
.memory dblx z1 z2
.memory dblx z2 z4
.memory dblx z3 z6
.memory dblx z4 z0
.memory dblx z5 z2
.memory dblx z6 z4
.memory dblx z7 z6
.connection negx x x
.memory negx z0 z0
.memory negx z1 z7
.memory negx z2 z6
.memory negx z3 z5
.memory negx z4 z4
.memory negx z5 z3
.memory negx z6 z2
.memory negx z7 z1

main:
    put pc a0 | put x z1
fetch:
    recall prog
    recall handler
    call code
    recall nextpc
    jmp fetch
opinc_h:
    recall incx
    ret
opdbl_h:
    recall dblx
    ret
opneg_h:
    recall negx
    ret
opend_h:
    halt
