; prog34: a plastic table filled under 40 keys and read back.
.register k k0 k1 k2 k3 k4 k5 k6 k7 k8 k9 k10 k11 k12 k13 k14 k15 k16 k17 k18 k19 k20 k21 k22 k23 k24 k25 k26 k27 k28 k29 k30 k31 k32 k33 k34 k35 k36 k37 k38 k39
.register v v0 v1 v2 v3 v4 v5 v6 v7 v8 v9 v10 v11 v12 v13 v14 v15 v16 v17 v18 v19 v20 v21 v22 v23 v24 v25 v26 v27 v28 v29 v30 v31 v32 v33 v34 v35 v36 v37 v38 v39 nil
.register out v0 v1 v2 v3 v4 v5 v6 v7 v8 v9 v10 v11 v12 v13 v14 v15 v16 v17 v18 v19 v20 v21 v22 v23 v24 v25 v26 v27 v28 v29 v30 v31 v32 v33 v34 v35 v36 v37 v38 v39 nil
.connection tab k v plastic default nil
.connection nk k k
.memory nk k0 k1
.memory nk k1 k2
.memory nk k2 k3
.memory nk k3 k4
.memory nk k4 k5
.memory nk k5 k6
.memory nk k6 k7
.memory nk k7 k8
.memory nk k8 k9
.memory nk k9 k10
.memory nk k10 k11
.memory nk k11 k12
.memory nk k12 k13
.memory nk k13 k14
.memory nk k14 k15
.memory nk k15 k16
.memory nk k16 k17
.memory nk k17 k18
.memory nk k18 k19
.memory nk k19 k20
.memory nk k20 k21
.memory nk k21 k22
.memory nk k22 k23
.memory nk k23 k24
.memory nk k24 k25
.memory nk k25 k26
.memory nk k26 k27
.memory nk k27 k28
.memory nk k28 k29
.memory nk k29 k30
.memory nk k30 k31
.memory nk k31 k32
.memory nk k32 k33
.memory nk k33 k34
.memory nk k34 k35
.memory nk k35 k36
.memory nk k36 k37
.memory nk k37 k38
.memory nk k38 k39
.connection nv v v
.memory nv v0 v1
.memory nv v1 v2
.memory nv v2 v3
.memory nv v3 v4
.memory nv v4 v5
.memory nv v5 v6
.memory nv v6 v7
.memory nv v7 v8
.memory nv v8 v9
.memory nv v9 v10
.memory nv v10 v11
.memory nv v11 v12
.memory nv v12 v13
.memory nv v13 v14
.memory nv v14 v15
.memory nv v15 v16
.memory nv v16 v17
.memory nv v17 v18
.memory nv v18 v19
.memory nv v19 v20
.memory nv v20 v21
.memory nv v21 v22
.memory nv v22 v23
.memory nv v23 v24
.memory nv v24 v25
.memory nv v25 v26
.memory nv v26 v27
.memory nv v27 v28
.memory nv v28 v29
.memory nv v29 v30
.memory nv v30 v31
.memory nv v31 v32
.memory nv v32 v33
.memory nv v33 v34
.memory nv v34 v35
.memory nv v35 v36
.memory nv v36 v37
.memory nv v37 v38
.memory nv v38 v39
.mov out v
main:
    put k k0 | put v v0
fill:
    store tab
    recall nk | recall nv
    cmp k k39
    jne fill
    store tab
    put k k0
read:
    recall tab
    mov out v
    recall nk
    cmp k k39
    jne read
    recall tab
    halt
