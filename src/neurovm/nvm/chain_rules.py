"""Capacity rules for patterns recalled from random codes that travel on (into the
registers the jumps read, along chains of recalls and movs, into comparisons) and for
tables keyed by random codes that the run rewrites and reads back. Each rule
warns (CapacityWarning) below the neurons per symbol at which a held-out campaign saw the
NVM part from the RVM; called by :func:`neurovm.nvm.capacity.check_capacity`."""

from __future__ import annotations

import itertools
import warnings

from neurovm.nvm.capacity import CapacityWarning
from neurovm.nvm.flow import predecessors, shortest_cycle, successors, trace_back


def recalled_names(prog) -> set[str]:
    """The connections some address of ``prog`` recalls (the heap's are always declared)."""
    return {name for ins in prog.code for name in ins.recalls}


def stored_names(prog) -> set[str]:
    """The connections some address of ``prog`` stores into."""
    return {name for ins in prog.code for name in ins.stores}


#: Random neurons per symbol under which a chain across connections warns (valid16 A1).
CHAIN_NEURONS = 16
CHAIN_KINDS = ("user", "mov", "heap")  # the program's own connections, movs and the heap's


#: Random neurons per symbol under which a register whose patterns go round a cycle of
#: recalls and movs warns where it writes jmp (valid19 A5: linked_list's cur -> nxt -> cur,
#: then `mov jmp cur` and `rin`: silent parts on 3 of 16 seeds at x16, 1 at x32, none at x64).
CYCLE_JUMP_NEURONS = 64
#: Random neurons per symbol under which a recall from random codes straight into a register
#: that `jmp REG` / `call REG` reads warns (valid20 A4: `rem` keyed by hp into hv, then `jmp
#: hv`: one seed of 40 dropped its gates at x16 with no word; 24 of 24 equal at x24 and x32);
#: CYCLE_JUMP_NEURONS where a self-recall table walks the key register (valid27 B6: an
#: interpreter's pc walked by `nextpc` keying `code` into op, `call op`: 3 of 16 seeds
#: parted at x32, none of 16 at x64).
JUMP_VIA_NEURONS = 32


def _cycle_through(prog, start: str) -> str | None:
    """A cycle of two or more registers through ``start`` along the program's connections
    and movs, one step of it a plastic table the run rewrites (``"cur -> nxt -> cur"``), or
    None. Self-recall tables are :func:`chained_recalls`'s. (valid20 B2: heap_list's hv at
    x16-x32 ran equal on 30 of 30: the shortest cycle through a table the run rewrites.)"""
    steps: dict[str, set[str]] = {}
    for c in prog.connections:
        if c.kind in CHAIN_KINDS and c.src != c.dst and not c.dst.startswith("__"):
            steps.setdefault(c.src, set()).add(c.dst)
    rewritten = {(c.src, c.dst) for c in prog.connections if c.kind == "user" and c.plastic}
    return shortest_cycle(steps, start,
                           lambda cycle: any(p in rewritten for p in itertools.pairwise(cycle)))


def walked_registers(prog, used: set[str], movs: bool = True) -> dict[str, str]:
    """Register -> how a fixed self-recall table of the program that the code recalls walks
    it (``"pc -> pc ('nextpc')"``), and (``movs``) on through the movs the code makes
    (valid28 C4: `mov pc2 pc`, the jump table keyed by pc2). The heap's `nxt` is not
    counted: `rem` keyed by hp walked so, then `jmp hv`, ran equal at x32 with 8 and 20
    cells (valid20 A4, valid28 C8), and parted on 2 of 40 seeds with 60 (left open)."""
    out = {c.src: f"{c.src} -> {c.src} ({c.name!r})" for c in prog.connections
           if c.kind == "user" and c.src == c.dst and c.name in used and not c.plastic}
    while movs and (new := {c.dst: f"{out[c.src]}, moved into {c.dst!r}" for c in prog.connections
                            if c.kind == "mov" and c.name in used and c.src in out
                            and c.dst not in out}):
        out.update(new)
    return out


def check_mixed_chains(compiled, random: set[str]) -> None:
    """A pattern recalled from a random key (never clean) that keys the next recall of
    another connection: the self-recall chains are followed (:func:`chained_recalls`), these
    are not, and under CHAIN_NEURONS per symbol they lost symbols (valid16 A1: `mov y x`,
    then `recall` keyed by y, at 8 per symbol: a sorted array ended with nil, exit 0)."""
    prog = compiled.program
    per = {r: compiled.codecs[r].size / max(1, len(compiled.codecs[r].symbols)) for r in random}
    # the registers `jmp REG` and `call REG` recall ipt from (Hadamard: the assembler's rule)
    via = {c.src for c in prog.connections
           if c.kind == "core" and c.dst == "ipt" and c.src not in ("ipt", "spt", "jmp")}
    used = recalled_names(prog)
    walked = walked_registers(prog, used)
    for c in prog.connections:  # (valid17 A3: `mov jmp f` at x6, then `jeq`: parted silently)
        if c.src not in per or c.src == c.dst or c.name not in used:
            continue
        if c.kind == "mov" and c.dst == "jmp":
            cycle = _cycle_through(prog, c.src)
            need = CYCLE_JUMP_NEURONS if cycle else CHAIN_NEURONS
        elif c.kind in CHAIN_KINDS and c.dst in via:  # (a mov as one into jmp)
            cycle, need = None, CHAIN_NEURONS if c.kind == "mov" else JUMP_VIA_NEURONS
            if c.src in walked and c.kind != "mov":  # (valid27 B6: an interpreter's pc;
                cycle, need = walked[c.src], CYCLE_JUMP_NEURONS  # valid28 C4, C8)
        else:
            continue
        if per[c.src] < need:
            how = f", whose patterns go round {cycle}," if cycle else ""
            name = {"__heap": "`rem`", "__ref": "`drf`"}.get(c.name, repr(c.name))
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: {name} writes {c.dst} from random codes of {c.src!r}{how} "
                f"at {per[c.src]:.3g} neurons per symbol: the jumps read ipt from there, and the "
                f"NVM may part from the RVM; give {c.src!r} {need} or more per symbol "
                f"(.codec {c.src} random x{need})"), stacklevel=4)
            break
    for c1 in prog.connections:  # (valid19 A3: the middle register Hadamard parted alike)
        if (c1.src not in random or c1.kind not in CHAIN_KINDS or c1.name not in used
                or prog.register(c1.dst).real):  # (valid27 B7: one the code never recalls)
            continue
        # a Hadamard middle register only where it keys a `cmp` (valid19 A3 parted there;
        # valid20 C2: a recall keyed so ran equal on 20 of 20 seeds at x8-x12)
        c2 = next((c for c in prog.connections if c.src == c1.dst and c.kind in CHAIN_KINDS
                   and c is not c1 and c.name in used and not prog.register(c.dst).real
                   and (c1.dst in per or c.dst.startswith("__cm"))), None)
        thin = min(per[c1.src], per.get(c1.dst, per[c1.src]))
        if c2 is not None and thin < CHAIN_NEURONS:
            keyed = "a `cmp`" if c2.dst.startswith("__cm") else repr(c2.name)
            both = (c1.src, c1.dst) if c1.dst in per and c1.dst != c1.src else (c1.src,)
            give = (f"{' and '.join(map(repr, both))} {CHAIN_NEURONS} or more per symbol ("
                    + ", ".join(f".codec {r} random x{CHAIN_NEURONS}" for r in both) + ")")
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: {c1.dst!r} takes patterns recalled from random codes of "
                f"{c1.src!r} ({c1.name!r}) and keys {keyed} with them, at {thin:.3g} random "
                f"neurons per symbol: crosstalk compounds along such chains, and the NVM may "
                f"part from the RVM; give {give}"), stacklevel=4)
            return


#: Random neurons per symbol under which a compared register a self-recall chain walks warns.
WALKED_CMP_NEURONS = 32


def check_walked_comparisons(compiled, drifted: dict, random: set[str]) -> None:
    """A ``cmp`` of a random-coded register that a self-recall chain walks (or a recall from
    another random register writes, valid18 A4, directly or through movs), compared again and
    again on
    the one table: the replay of :func:`_check_comparisons` starts from W(0) each time and the
    table's erase is not exact with random codes, so under WALKED_CMP_NEURONS per symbol it
    can miss a wrong answer (valid17 A1: a search tree's `less` walks t by `succ` and
    compares `cmp t y`; at 23 per symbol one seed of 12 faulted with no warning, at 46 none)."""
    from neurovm.nvm.compare_check import _sides

    codecs = compiled.codecs
    conns = compiled.program.connections
    recalled = {c.dst: c.src for c in conns  # (valid18 A4: r5 from r6)
                if c.kind == "user" and c.src != c.dst and codecs.get(c.src) is not None
                and codecs[c.src].kind == "random"}
    moved = dict(recalled)  # (valid19 A1: recall f -> y, mov z y, cmp z w)
    # (valid20 A3: `mov hp res`, res random, then `rem` keyed by hp into a random hv, `mov res
    # hv` and `cmp res nil`: one seed of 32 faulted at x16, none at x24-x32; heap_list's `cmp
    # hv r0` of the recalled hv itself ran equal on 30 of 30 at x16, valid20 B2)
    used = recalled_names(compiled.program)
    fed = random | {c.dst for c in conns if c.kind in CHAIN_KINDS and c.src in random}
    heaped = {c.dst: c.src for c in conns if c.kind == "heap" and c.name in used
              and c.src != c.dst and c.src in fed and c.dst in random}
    moved.update({c.dst: heaped[c.src] for c in conns if c.kind == "mov" and c.name in used
                  and c.src in heaped and c.dst in random and c.dst not in moved})
    moved.update({r: r for r in drifted})
    while new := {c.dst: moved[c.src] for c in conns
                  if c.kind == "mov" and c.src in moved and c.dst not in moved}:
        moved.update(new)
    for a, b, _ in sorted(_sides(compiled)):
        # (valid19 A1: against a Hadamard register too, for a side a `mov` fills: `cmp z w`,
        # w put from a literal, seed 7 of x16 answered wrongly with exit 0; against a literal
        # alike, valid20 A3; a walked side against a Hadamard one or a literal is the drifted
        # replay's, which ran equal)
        both = all(codecs.get(r) is not None and codecs[r].kind == "random" for r in (a, b))
        for r in (a, b):
            cd = codecs.get(r)
            if cd is None or cd.kind != "random" or not (both or r in moved and r not in
                                                         drifted and r not in recalled):
                continue
            per = cd.size / max(1, len(cd.symbols))
            how = ("which a chain of recalls walks" if r in drifted else
                   f"which recalls from random codes of {recalled[r]!r} write" if r in recalled
                   else f"which a `mov` fills from patterns recalled from {moved[r]!r}"
                   if r in moved else None)
            if how is not None and per < WALKED_CMP_NEURONS:
                warnings.warn(CapacityWarning(
                    f"{compiled.program.source_file}: `cmp {a} {b}` compares {r!r}, {how}, "
                    f"at {per:.3g} random neurons per symbol: comparisons "
                    "repeated on one table (its erase is not exact with random codes) can part "
                    f"the NVM from the RVM; give it {WALKED_CMP_NEURONS} or more per symbol "
                    f"(.codec {r} random x{WALKED_CMP_NEURONS})"), stacklevel=4)
                return


#: Random neurons per symbol under which the keys of a plastic table the run stores back
#: what it recalled from warn (valid21 A1: a word counter, `recall freq` / `recall up` /
#: `store freq` keyed by a random w: at x16 4 of 40 seeds gave wrong counts or faults with
#: no word, exit 0 on some; 10 words, 80 stores: 7 of 16 at x16, 1 of 16 at x24; valid22 A4:
#: 350 stores, 2 of 32 at x32, none at x48 and x64; float64 alike: each store's crosstalk
#: leaks into the other keys' cells, and the count read back off is stored again).
REWRITTEN_TABLE_NEURONS = 64


def _stores_what_it_recalled(prog, table, pred: list[set[int]], noisy: set[str]) -> str | None:
    """The table of ``noisy`` (``table`` itself, or another) from which the code recalled
    a value that a `store` of ``table`` (the heap's `mem`) stores, else None: the code before
    it recalled from a table of ``noisy`` (those keyed by random codes, ``table`` among
    them: valid25 A4, two tables storing into each other), directly or through recalls,
    movs, a push and pop of the value register (`recall freq`, `call bump`, `store freq`;
    valid22 A1), back along the control flow however far (:func:`flow.trace_back`: round a
    loop's back edge, valid24 A2, into a called routine, valid25 A4). A value `put` or read
    in first is clean: counter.nasm's `stop`, valid14's storeloop and valid19's wear ran
    equal at x16 on 16 of 16 seeds."""
    sites = [(i, table.dst) for i, ins in enumerate(prog.code) if table.name in ins.stores]
    got = trace_back(prog, pred, sites,
                     lambda reg, w, ins: w.name if w is not None and w.name in noisy else None)
    return got or None


def _carried(prog, seeds: dict[str, str], used: set[str], skip: set[str]) -> dict[str, str]:
    """``seeds`` (register -> the random register whose patterns it holds) carried on along
    the recalls and movs the code makes, any number of them, into registers neither real
    nor in ``skip`` (and not on from those)."""
    out = dict(seeds)
    while new := {c.dst: out[c.src] for c in prog.connections if c.kind in CHAIN_KINDS
                  and c.name in used and c.src in out and c.dst not in out
                  and c.src not in skip and c.dst not in skip
                  and not prog.register(c.dst).real}:
        out.update(new)
    return out


def fed_from_random(prog, random: set[str], used: set[str]) -> dict[str, str]:
    """Register -> the random register whose recalled patterns reach it: one recall (user,
    heap or mov) from random codes, then any number of movs and recalls (valid23 A2: `recall
    cat`, `mov c2 c`, then the table keyed by c2; valid26 A1: `recall m1`, `recall m2`)."""
    first = {d.dst: d.src for d in prog.connections if d.src in random and d.src != d.dst
             and d.kind in CHAIN_KINDS and d.name in used and d.dst not in random}
    return _carried(prog, first, used, random)


def check_rewritten_tables(compiled, random: set[str]) -> bool:
    """A plastic table (the program's, or the heap's) keyed by random codes, or by patterns
    a recall from random codes leaves (valid22 A3: `recall cat` from a random w into c, then
    `freq` keyed by c), whose code stores back what it recalled from it
    (:func:`_stores_what_it_recalled`), under REWRITTEN_TABLE_NEURONS per symbol: a warning
    (the compile-time checks see only W(0), recalled from clean keys). True where it warned."""
    prog = compiled.program
    if not random:
        return False
    fed = fed_from_random(prog, random, recalled_names(prog))
    noisy = {c.name for c in prog.connections if c.plastic and c.kind in ("user", "heap")
             and (c.src in random or c.src in fed)}
    pred = None  # (the flow, read once and only where a table may warn)
    for c in prog.connections:
        if not c.plastic or c.kind not in ("user", "heap"):
            continue
        key = c.src if c.src in random else fed.get(c.src)
        if key is None:
            continue
        cd = compiled.codecs[key]
        per = cd.size / max(1, len(cd.symbols))
        if per >= REWRITTEN_TABLE_NEURONS:
            continue
        pred = pred or predecessors(successors(prog))
        if source := _stores_what_it_recalled(prog, c, pred, noisy):
            def named(t: str) -> str:
                return {"__heap": "the heap"}.get(t, f"the plastic table {t!r}")

            how = "" if key == c.src else f"patterns recalled into {c.src!r} from "
            # (valid29 F4: a table only stored, from the heap, was said to store back)
            what = ("stores back what it recalled from it" if source == c.name else
                    f"stores into it what it recalled from {named(source)}, keyed by random "
                    "codes too")
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: {named(c.name)} is keyed by {how}random codes of "
                f"{key!r} at {per:.3g} neurons per symbol, and the run {what}: each "
                "store's crosstalk leaks into the other keys' cells, "
                f"and the NVM may part from the RVM; give {key!r} "
                f"{REWRITTEN_TABLE_NEURONS} or more per symbol "
                f"(.codec {key} random x{REWRITTEN_TABLE_NEURONS})"), stacklevel=4)
            return True
    return False


def _tainted(prog, random: set[str], used: set[str]) -> dict[str, str]:
    """Register -> the random register whose patterns may reach it along the program's
    recalls and movs (any number of them), from random codes other than those a jump reads
    (`.codec jmp random x16` ran equal: the jump rules hold those). A `cmp`'s scratch
    registers are left out: which comparison left `jmp` is read off the code
    (:func:`_noisy_writer`)."""
    reads = {c.src for c in prog.connections if c.dst == "ipt"}
    scratch = {"ipt", "spt", "jmp", "__cmk", "__cmv"}  # (jmp: traced, as a cmp's result)
    return _carried(prog, {r: r for r in random - reads}, used, scratch)


def _noisy_writer(prog, i: int, reg: str, tainted: dict[str, str],
                  pred: list[set[int]]) -> str | None:
    """The random register whose patterns what ``reg`` holds at address ``i`` may carry: it
    is fed from one, or (back along the flow however far, through movs, pushes and pops,
    the heap and stash tables, into called routines) a `cmp` of one wrote `jmp` (valid24
    A1: eight `nop`s or six recalls between, `jmp` moved through a register; valid25 A1-A3:
    the `cmp` in a called routine, `jmp` pushed and popped or kept in the heap, 70
    `nop`s up), else None."""
    def judge(r: str, w, ins):
        if w is None:
            return tainted.get(r)
        if w.src == "__cmv":  # `cmp A B k/5`: A and B (a register or a symbol of A) are
            words = ins.note.split()  # read off the note
            return next((tainted[x] for x in words[1:3] if x in tainted), False)
        return None

    return trace_back(prog, pred, [(i, reg)], judge)


def _noisy_keys(prog, succ, pred, starts, tables: dict, memo: dict) -> str | None:
    """A key of ``tables`` that code a jump may run into (from the addresses ``starts``, the
    jump's successors) writes with what ipt keys there (a `put`, or a mov or recall of a
    register some put there wrote) and then, before any clean write of it, recalls its
    table with (valid25 B2: a key moved from a register put before the jump, or the heap's
    `rem` keyed by an address allocated before, ran equal; B3: one never recalled after its
    write; valid26 B1: one read in, popped or moved clean over it first), else None. ``memo``: per key, the addresses that run on to
    its table's recall, shared by a program's jumps where the same registers are noisy (a
    walk per jump and write made the rule cubic in the program's length)."""
    conns = prog.connections_by_name
    ahead, todo = set(), list(starts)
    while todo:  # (not on from a `ret`: its ipt comes back from the stack, clean, valid25
        j = todo.pop()  # b_subjeq and b_rin ran equal)
        if j not in ahead:
            ahead.add(j)
            todo.extend(succ[j] if "ret" not in prog.code[j].recalls else ())
    recalled = [conns[n] for j in ahead for n in prog.code[j].recalls if n in conns]
    noisy = {c.dst for c in recalled if c.kind == "put"}  # (a pop is clean: b_pushpop)
    while new := {c.dst for c in recalled if c.src in noisy and c.kind in CHAIN_KINDS} - noisy:
        noisy |= new

    def writes(j: int, key: str) -> bool | None:  # True: noisy, False: clean, None: none
        into = [c for n in prog.code[j].recalls if n in conns
                and (c := conns[n]).dst == key and c.src != c.dst]
        return None if not into else any(c.kind == "put" or c.src in noisy for c in into)

    def recalling(key: str) -> set[int]:  # the addresses that run on to a recall of the
        found = {k for k, ins in enumerate(prog.code)  # table, not past a clean write of the
                 if tables[key].name in ins.recalls}  # key (the full flow: a key outlives a
        todo = list(found)  # `ret`), by one walk back from the recalls
        while todo:
            for p in pred[todo.pop()]:
                if p not in found and writes(p, key) is not False:
                    found.add(p)
                    todo.append(p)
        return found

    state = frozenset(noisy)
    for j in sorted(ahead):
        for key in (k for k in tables if writes(j, k)):
            if (reach := memo.get((key, state))) is None:
                reach = memo[key, state] = recalling(key)
            if succ[j] & reach:
                return key
    return None


def check_branch_puts(compiled, random: set[str]) -> None:
    """valid22 A6: `cmp w yes` (w random), `jeq one`, then `put loc p0` with loc the key of a
    table into a real register: the branch recalls ipt from the jmp the comparison left (a
    recall under w's random pattern), and whatever ipt keys after it (puts, jumps, calls,
    and movs and recalls of what those wrote) carries the crosstalk: the real vector came
    back 1e-4 to 0.11 off at x16 to x256, float64 alike, with nine or seventy `nop`s between,
    a `jmp` or a `call` to the put, or a `put` into another register moved on (valid23 A1,
    A3), and where `jmp` or the register of a `jmp REG` holds patterns moved, recalled,
    pushed or stored from random codes (valid24 A1, valid25 A1-A3: :func:`_noisy_writer`).
    No sigma cleans a real value, so it warns at any size where such a jump may run on into
    code that writes such a key with what ipt keys and then recalls its table
    (:func:`_noisy_keys`). `rin` is not counted: its jumps on random codes ran equal
    (valid25 B1)."""
    prog = compiled.program
    conns = prog.connections_by_name
    used = recalled_names(prog)
    tables = {c.src: c for c in prog.connections if c.kind == "user" and c.name in used
              and prog.register(c.dst).real}
    if not tables or not random:
        return
    succ = successors(prog)
    tainted, pred, memo = _tainted(prog, random, used), predecessors(succ), {}
    jumps = [(i, ins, jump) for i, ins in enumerate(prog.code)
             for jump in (conns[n] for n in ins.recalls if n in conns)
             if jump.dst == "ipt" and jump.src not in ("ipt", "spt") and jump.name != "rin"]
    # every jump at once first: what runs after any of them, with every register some put
    # there wrote noisy, holds each jump's own case (one walk where none warns: the walks
    # per jump made the rule quadratic to cubic in the program's length)
    if not jumps or _noisy_keys(prog, succ, pred, {j for i, *_ in jumps for j in succ[i]},
                                tables, {}) is None:
        return
    for i, ins, jump in jumps:
        if ((reg := _noisy_writer(prog, i, jump.src, tainted, pred)) is not None
                and (key := _noisy_keys(prog, succ, pred, succ[i], tables, memo)) is not None):
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: `{ins.note}` jumps on patterns from random codes of "
                f"{reg!r} (through {jump.src!r}), and the code it runs on into writes "
                f"{key!r}, the key of {tables[key].name!r} into the real register "
                f"{tables[key].dst!r}, with what ipt keys there (puts), and recalls it: the "
                "jump's crosstalk goes with them, and no sigma cleans a real value (1e-4 to "
                f"0.11 off at any size); give {reg!r} Hadamard codes"), stacklevel=4)
            return
