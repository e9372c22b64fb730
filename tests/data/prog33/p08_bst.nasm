.register node t0 t1 t2 t3 t4 t5 t6 nil
.register key k0 k1 k2 k3 k4 k5 k6 k7 k8
.register tgt k0 k1 k2 k3 k4 k5 k6 k7 k8
.register k k0 k1 k2 k3 k4 k5 k6 k7 k8
.register found yes no
.register depth d0 d1 d2 d3 d4
.connection kof node key
.connection lft node node default nil
.connection rgt node node default nil
.connection less k k default k8
.connection dn depth depth
.mov key k
.memory kof t0 k4
.memory kof t1 k2
.memory kof t2 k6
.memory kof t3 k1
.memory kof t4 k3
.memory kof t5 k5
.memory kof t6 k7
.memory kof nil k0
.memory lft t0 t1
.memory lft t1 t3
.memory lft t2 t5
.memory rgt t0 t2
.memory rgt t1 t4
.memory rgt t2 t6
.memory less k0 k1
.memory less k1 k2
.memory less k2 k3
.memory less k3 k4
.memory less k4 k5
.memory less k5 k6
.memory less k6 k7
.memory less k7 k8
.memory dn d0 d1
.memory dn d1 d2
.memory dn d2 d3
.memory dn d3 d4
.program main main tgt=k5
.program miss main tgt=k8
.program root main tgt=k4
.program low main tgt=k1
main:
    put node t0 | put found no | put depth d0
look:
    cmp node nil
    jeq stop
    recall kof
    cmp key tgt
    jeq hit
    mov k key
walk:                  ; is tgt < key ? walk k downward? use less: k -> k+1 upward from key until tgt or k8
    recall less
    cmp k tgt
    jeq goright
    cmp k k8
    jne walk
    recall lft | recall dn
    jmp look
goright:
    recall rgt | recall dn
    jmp look
hit:
    put found yes
stop:
    halt
