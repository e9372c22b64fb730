"""Capacity rules for random codes that go round or pile up: a register on a cycle of the
code's recalls and movs (:func:`check_cycles`), the registers `rin` jumps on
(:func:`check_rin_jumps`), and stores into tables keyed by random codes
(:func:`check_stored_tables`). Each warns (CapacityWarning) below the neurons per symbol at
which a held-out campaign saw the NVM part from the RVM; called by
:func:`neurovm.nvm.capacity.check_capacity`."""

from __future__ import annotations

import warnings

import numpy as np
import torch

from neurovm.nvm.capacity import CHAIN_PATIENCE, CHAIN_TOLERANCE, CapacityWarning
from neurovm.nvm.chain_rules import (
    CHAIN_KINDS,
    fed_from_random,
    recalled_names,
    stored_names,
    walked_registers,
)
from neurovm.nvm.flow import shortest_cycle
from neurovm.nvm.learning import sigma

#: Random neurons per symbol under which a register whose patterns go round a cycle of two
#: or more registers, along movs and fixed tables the code recalls, warns (valid27 B3:
#: `mov r0 r1 | mov r1 r0` thirty times at x16 parted on 2 of 8 seeds, in a loop of 60
#: rounds on 5 of 6 at x16 and 2 of 8 at x32, a ring of 8 registers on 8 of 8 at x16, none
#: at x64; B4: tables f: a -> b and g: b -> a walked 40 rounds faulted at x16; valid28 C2:
#: plastic tables the code never stores as fixed ones; C3: three tables gone round 200 times
#: still parted on 2 of 40 seeds at x64, none of 24 at x128 in 40 rounds; self-recall
#: tables are :func:`chained_recalls`'s, which replays them).
CYCLE_NEURONS = 64


def check_cycles(compiled, random: set[str]) -> None:
    """A random register on a cycle of the code's movs and fixed tables (each pattern
    recalled from the last, round and round) under CYCLE_NEURONS per symbol: a warning.
    The other registers on it random or Hadamard: a Hadamard one's orthogonal keys clean
    some of the crosstalk on the way, not all of it (heap_list's hv at x16, its cycle
    hv -> hp -> r0 -> head -> hv through Hadamard ones, ran equal on 30 of 30 seeds, valid20
    B2; but `mov r0 r1 | mov r1 r0` thirty times with r0 random and r1 Hadamard parted on 6
    of 24 seeds at x16, 5 of 24 at x32 and none at x64 (4 symbols: 1 of 48 there), a bubble sort moving a random `y`
    through a Hadamard `x` at x8-x12, a rotation of three registers at x8 with exit 0: prog33,
    where no rule warned); cycles through a plastic table are the rewritten-table and jump
    rules'. An all-random cycle is named before one through Hadamard registers."""
    prog = compiled.program
    used = recalled_names(prog)
    stored = stored_names(prog)
    steps: dict[str, set[str]] = {}  # every register's
    for c in prog.connections:  # (a plastic table never stored is as fixed: valid28 C2)
        if (c.kind in CHAIN_KINDS and c.name in used and c.src != c.dst
                and not (c.plastic and c.name in stored)):
            steps.setdefault(c.src, set()).add(c.dst)
    among = {r: {d for d in to if d in random} for r, to in steps.items() if r in random}
    for r in sorted(random):
        cd = compiled.codecs[r]
        per = cd.size / max(1, len(cd.symbols))
        if per >= CYCLE_NEURONS:
            continue
        via = ""
        if (cycle := shortest_cycle(among, r)) is None and (
                cycle := shortest_cycle(steps, r)) is not None:
            hadamard = sorted({h for h in cycle.split(" -> ") if h not in random})
            via = f", through the Hadamard register{'s' * (len(hadamard) > 1)} {', '.join(map(repr, hadamard))}"
        if cycle is not None:
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: the patterns of {r!r} go round {cycle} (movs and fixed "
                f"tables the code recalls, each keyed by the last{via}) at {per:.3g} random neurons "
                "per symbol: crosstalk compounds round such a cycle, and the NVM may part from "
                f"the RVM; give the random registers on it {CYCLE_NEURONS} or more per symbol (.codec "
                f"{r} random x{CYCLE_NEURONS}) or Hadamard codes"), stacklevel=4)
            return


#: Random neurons per symbol under which `jmp`, in a program whose code has a `rin`, and
#: the registers that write it warn (valid27 B5: examples/countdown.nasm's `mov jmp num`,
#: `rin` with `jmp` or `num` at x16 dropped its gates on 1 and 2 of 16 seeds; 24 of 24 equal
#: at x32).
RIN_NEURONS = 32
#: ... and under this where `jmp` and a register that writes it are both random (valid28 C5:
#: 60 levels deep, 4 of 32 seeds parted at x32; none of 16 at x64 or with one side random),
#: and where a self-recall table of 16 symbols or more walks the register that writes it
#: (valid29 F1: recursion 50 deep, `n` walked by `dec` and moved into jmp, parted on 1 of
#: 40 seeds at x32 with no word; countdown's 5 symbols, walked 3 steps, ran equal at x32).
RIN_BOTH_NEURONS = 64


def check_rin_jumps(compiled, random: set[str]) -> None:
    """`rin` recalls ipt from `jmp`: a random `jmp`, or a random register with a way into
    it (recalls and movs the code makes), under RIN_NEURONS per symbol warns."""
    prog = compiled.program
    used = recalled_names(prog)
    if "rin" not in used:
        return
    feeds = {"jmp"}
    while new := {c.src for c in prog.connections if c.kind in CHAIN_KINDS and c.name in used
                  and c.dst in feeds and c.src not in feeds}:
        feeds |= new
    both = "jmp" in random and len(feeds & random) > 1  # (valid28 C5: jmp and num random)
    walked = walked_registers(prog, used, movs=False)
    for r in sorted(feeds & random):
        cd = compiled.codecs[r]
        per = cd.size / max(1, len(cd.symbols))
        long_walk = r in walked and len(cd.symbols) >= STORED_WALKED_KEYS
        need = RIN_BOTH_NEURONS if both or long_walk else RIN_NEURONS
        if per < need:
            how = "" if r == "jmp" else ", which writes jmp,"
            if long_walk:
                how = f"{how} walked {walked[r]}{',' if how else ''}"
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: `rin` recalls ipt from jmp, and {r!r}{how} holds random "
                f"codes at {per:.3g} neurons per symbol: a return may open no gate, and the "
                f"NVM may part from the RVM; give {r!r} {need} or more per symbol "
                f"(.codec {r} random x{need}) or Hadamard codes"), stacklevel=4)
            return


#: Random neurons per symbol under which a plastic table keyed by random codes that the code
#: stores into warns, and under STORED_MANY_NEURONS where its keys number STORED_MANY_KEYS or
#: more (valid27 B1: put values stored under 12 and 24 keys and read back parted on 3 and 7 of
#: 16 seeds at x8; at x16 on none of 16 with 12 or 24 keys, 1 of 16 and 1 of 32 with 64 keys,
#: 1 of 30 with 128; at x24 on 1 of 32 with 96 keys, which the margin check warned).
STORED_TABLE_NEURONS = 16
STORED_MANY_NEURONS, STORED_MANY_KEYS = 32, 32
#: ... and under this where a self-recall table walks the key register, of 16 symbols or
#: more (valid28 C7: each of 31 keys stored once with a read-in value and read back under
#: the same walk: 8 of 16 seeds parted at x16, 1 of 16 at x24, 2 of 40 at x32, and with 16
#: keys 1 of 16 at x16; the walk alone ran equal; examples/counter.nasm's `stop`, 8 keys
#: walked by `succ`, ran equal at x16).
STORED_WALKED_NEURONS, STORED_WALKED_KEYS = 64, 16


def check_stored_tables(compiled, random: set[str]) -> None:
    """A store into a plastic table (the program's or the heap) keyed by random codes: the
    store-erase rule is exact only on orthogonal keys, so each store disturbs the cells
    written before it, and the W(0) margins say nothing of that. Under the bounds above, a
    warning."""
    prog = compiled.program
    stored = stored_names(prog)
    used = recalled_names(prog)
    fed, walked = fed_from_random(prog, random, used), walked_registers(prog, used, movs=False)
    for c in prog.connections:
        if (not c.plastic or c.kind not in ("user", "heap") or c.name not in stored
                or prog.register(c.dst).real):
            continue  # (a real one: capacity._check_real_recalls warns at any size)
        key = c.src if c.src in random else fed.get(c.src)  # (valid28 C6: `mov k w`)
        if key is None:
            continue
        cd = compiled.codecs[key]
        per = cd.size / max(1, len(cd.symbols))
        need = (STORED_WALKED_NEURONS if c.src == key and key in walked
                and len(cd.symbols) >= STORED_WALKED_KEYS else STORED_MANY_NEURONS
                if len(cd.symbols) >= STORED_MANY_KEYS else STORED_TABLE_NEURONS)
        if per < need:
            name = {"__heap": "the heap"}.get(c.name, f"the plastic table {c.name!r}")
            how = (f", walked by {walked[key]}" if need == STORED_WALKED_NEURONS else ""
                   if key == c.src else f", through {c.src!r}")
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: the code stores into {name}, keyed by random codes of "
                f"{key!r} ({len(cd.symbols)} symbols{how}) at {per:.3g} neurons per symbol: "
                "the store-erase rule is exact only on orthogonal keys, so each store "
                "disturbs the cells written before it, and the NVM may part from the RVM; "
                f"give {key!r} {need} or more per symbol (.codec {key} random x{need})"),
                stacklevel=4)
            return


def walk_from_clean_codes(compiled, conns, rounds: int):
    """cap32 X6: each self-recall table in ``conns`` walked from every clean code as a run
    walks it, each pattern the recall of the last (the worst of a round that
    :func:`~neurovm.nvm.capacity.chained_recalls` follows can come from another key each
    round, and so never follow one long walk: s3 -> s1 -> s1 ... at x32 lost s1 at the 32nd
    recall, no word). The first pattern lost, as chained_recalls, or None."""
    from neurovm.nvm.codec import DECODE_THRESHOLD

    for c in conns:
        keys, vals = compiled.codecs[c.src], compiled.codecs[c.dst]
        pairs = compiled.program.memories[c.name]
        syms = [k for k in pairs if k in keys.index]
        if keys.kind != "random" or not syms:
            continue
        x = keys.patterns[[keys.index[k] for k in syms]]
        recall = _table_recall(compiled.weights[c.name], x)
        low, history = np.full(len(syms), np.inf), []
        for depth in range(1, rounds + 1):
            live = [i for i, k in enumerate(syms) if k in pairs]  # (an unbound key faults)
            if not live:
                break
            if len(live) < len(syms):
                history = []
            syms, x, low = [pairs[syms[i]] for i in live], x[live], low[live]
            acts = sigma(recall(torch.from_numpy(x))).numpy()
            sims = vals.similarities(acts)  # [K, S_dst]
            rows, cols = np.arange(len(syms)), [vals.index[k] for k in syms]
            own = sims[rows, cols]
            sims[rows, cols] = -np.inf
            other = sims.max(1) if sims.shape[1] > 1 else np.full(len(syms), -1.0)
            lost = np.flatnonzero((own <= DECODE_THRESHOLD) | (other >= own))
            if len(lost):
                return float(own[lost[0]]), c.dst, str(syms[lost[0]]), depth
            x, low = acts, np.minimum(low, own)
            history.append(low.copy())
            if (len(history) > CHAIN_PATIENCE
                    and np.all(low >= history[-1 - CHAIN_PATIENCE] - CHAIN_TOLERANCE)):
                break
    return None


def _table_recall(weights: torch.Tensor, keys: np.ndarray):
    """``x -> x W^T`` in float64 for the walks of :func:`walk_from_clean_codes`, as a product
    through the table's K stored keys where W's rows lie in their span, as the compiled
    weights of a table do (the stores add ``(y - W x) x^T``): ``W = (W X) G^-1 X^T``, X the
    keys, G their Gram matrix, so a walk's round costs 2 K N per pattern, not N^2 (a 127-key
    chain at 4,096 neurons: 15 s -> 5 s to compile). Where the identity does not hold to
    1e-9 (weights given from outside, too few neurons for the keys), the dense product."""
    w = weights.detach().to(torch.float64)
    wt = w.T
    k, n = keys.shape
    if 2 * k >= n:
        return lambda x: x @ wt
    xk = torch.from_numpy(np.ascontiguousarray(keys.T, dtype=np.float64))  # [N_src, K]
    try:
        b = torch.linalg.solve(xk.T @ xk, (w @ xk).T)  # G^-1 (W X)^T  [K, N_dst]
    except RuntimeError:  # a singular Gram matrix: keys that repeat
        return lambda x: x @ wt
    # prog33 X1: the identity is checked on 4 random probes, not by allclose on the whole
    # [N, N] product (a 600-symbol register at x16: 13.5 s and 4.5 GB of the 40 s compile);
    # an error within 1e-9 max|W| per entry passes (|E r| <= 1e-9 max|W| |r|_1), as before
    r = torch.randn(n, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    gap = (w @ r - b.T @ (xk.T @ r)).abs()
    if not bool((gap <= 1e-9 * float(w.abs().max()) * r.abs().sum(0)).all()):
        return lambda x: x @ wt
    return lambda x: (x @ xk) @ b
