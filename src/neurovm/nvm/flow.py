"""The control flow of an assembled program, read off its gates: which addresses may follow
which. The capacity rules (:mod:`neurovm.nvm.chain_rules`) follow a value back to where it
was recalled, or a branch forward to what it runs, along it (valid24 A1, A2: a window of
addresses crossed a `halt`, missed a loop's back edge and a `cmp` nine addresses up).

Successors of an address: the next one where ``inc`` is open; the jump tables' targets (the
memories of ``call``, ``rin``, ``jump_REG`` and each `jeq`/`jne` site's connection, which
hold the addresses ipt is recalled to); the next one after a call (where its ``ret`` comes
back), and from a ``ret`` every such return site (valid25 A1: a `cmp` in a called routine
was not followed back from the caller's branch); none after a halt. An over-approximation:
a jump table's every target counts, whatever the key, and a return any caller's site.

:func:`trace_back` follows what a register holds back along the flow to where it was
written: through movs and recalls, and from a plastic table's recall (a `pop`, the heap's
`rem`, a stash table) to the store that put the value there (valid25 A2)."""

from __future__ import annotations


def successors(prog) -> list[set[int]]:
    """For each address of ``prog.code``, the addresses that may run next."""
    n = len(prog.code)
    into_ipt = {c.name: c for c in prog.connections if c.dst == "ipt"}
    targets = {name: {int(v) for v in prog.memories.get(name, {}).values()
                      if isinstance(v, str) and v.isdigit() and int(v) < n}
               for name in into_ipt}
    out: list[set[int]] = []
    returns = {i + 1 for i, ins in enumerate(prog.code) if "push" in ins.recalls
               and any(name in into_ipt and name != "inc" for name in ins.recalls)}
    for i, ins in enumerate(prog.code):
        nxt: set[int] = set()
        if not ins.halt:
            for name in ins.recalls:
                if name == "inc" or (name in into_ipt and "push" in ins.recalls):
                    nxt.add(i + 1)  # (a call: its ret comes back to the next address)
                if name == "call":  # the site's own entry, keyed by its pad address
                    site = prog.memories.get("call", {}).get(str(i + 1))
                    nxt |= {int(site)} if site is not None else targets["call"]
                elif name == "ret":
                    nxt |= returns
                elif name in into_ipt and name != "inc":
                    nxt |= targets[name]
        out.append({j for j in nxt if j < n})
    return out


def predecessors(succ: list[set[int]]) -> list[set[int]]:
    """The inverse of :func:`successors`."""
    pred: list[set[int]] = [set() for _ in succ]
    for i, nxt in enumerate(succ):
        for j in nxt:
            pred[j].add(i)
    return pred


def trace_back(prog, pred: list[set[int]], starts, judge) -> object:
    """Follow what a register holds back along the flow from ``starts`` (``(address, reg)``:
    the value ``reg`` holds as ``address`` runs), to each write of it. ``judge(reg, w, ins)``
    is asked of each register reached (``w`` None) and of each writer ``w`` of it (a
    connection recalled into it at the instruction ``ins``): a result ends the walk (it is
    returned), ``False`` ends the path (a clean code), None follows on: through a mov or a
    recall of a table to its key, and from a plastic table's recall to the stores of that
    table (the stored register's value there). None where no path judged a result."""
    conns = prog.connections_by_name
    todo = [(a, reg, None, True) for a, reg in starts]  # (address, reg, seek, at the start)
    seen: set = set()
    while todo:
        j, reg, seek, first = todo.pop()
        if (j, reg, seek, first) in seen:
            continue
        seen.add((j, reg, seek, first))
        if seek is None and (got := judge(reg, None, None)):
            return got
        ins = prog.code[j]
        w = None if first or seek is not None else next(
            (c for c in (conns[n] for n in ins.recalls if n in conns)
             if c.dst == reg and c.src != c.dst), None)
        got = judge(reg, w, ins) if w is not None else None
        if got is False:
            continue
        if got:
            return got
        if w is None:  # (a store of ``seek`` here: the value is the register's before it)
            later = None if seek is None or seek in ins.stores and not first else seek
            todo.extend((p, reg, later, False) for p in pred[j])
        elif w.plastic and w.kind in ("user", "heap", "stash"):
            todo.extend((p, w.dst, w.name, False) for p in pred[j])  # (the stored value)
            if w.kind != "stash":
                todo.extend((p, w.src, None, False) for p in pred[j])  # (its key's crosstalk)
        elif w.kind in ("user", "mov", "heap"):
            todo.extend((p, w.src, None, False) for p in pred[j])
    return None


def shortest_cycle(steps: dict[str, set[str]], start: str, ok=None) -> str | None:
    """Not of addresses but of registers: the shortest cycle of two or more through
    ``start`` along ``steps`` (register -> the registers its connections write) for which
    ``ok(cycle)`` holds (``"cur -> nxt -> cur"``), or None. Breadth first."""
    paths, todo = {start: [start]}, [start]
    while todo:
        here = todo.pop(0)
        for there in sorted(steps.get(here, ())):
            cycle = [*paths[here], start]
            if there == start and (ok is None or ok(cycle)):
                return " -> ".join(cycle)
            if there not in paths:
                paths[there] = [*paths[here], there]
                todo.append(there)
    return None
