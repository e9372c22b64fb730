"""The control flow of an assembled program, read off its gates: which addresses may follow
which. The capacity rules (:mod:`neurovm.nvm.chain_rules`) follow a value back to where it
was recalled, or a branch forward to what it runs, along it (valid24 A1, A2: a window of
addresses crossed a `halt`, missed a loop's back edge and a `cmp` nine addresses up).

Successors of an address: the next one where ``inc`` is open; the jump tables' targets (the
memories of ``call``, ``rin``, ``jump_REG`` and each `jeq`/`jne` site's connection, which
hold the addresses ipt is recalled to); the next one after a call (where its ``ret`` comes
back: the routine's body is not followed back from there); none after a ``ret`` or a halt.
An over-approximation: a jump table's every target counts, whatever the key."""

from __future__ import annotations

from collections import deque


def successors(prog) -> list[set[int]]:
    """For each address of ``prog.code``, the addresses that may run next."""
    n = len(prog.code)
    into_ipt = {c.name: c for c in prog.connections if c.dst == "ipt"}
    targets = {name: {int(v) for v in prog.memories.get(name, {}).values()
                      if isinstance(v, str) and v.isdigit() and int(v) < n}
               for name in into_ipt}
    out: list[set[int]] = []
    for i, ins in enumerate(prog.code):
        nxt: set[int] = set()
        if not ins.halt:
            for name in ins.recalls:
                if name == "inc" or (name in into_ipt and "push" in ins.recalls):
                    nxt.add(i + 1)  # (a call: its ret comes back to the next address)
                if name == "call":  # the site's own entry, keyed by its pad address
                    site = prog.memories.get("call", {}).get(str(i + 1))
                    nxt |= {int(site)} if site is not None else targets["call"]
                elif name in into_ipt and name not in ("inc", "ret"):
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


def reaching(succ: list[set[int]], goals: set[int]) -> set[int]:
    """The addresses from which some address of ``goals`` may run (``goals`` included)."""
    pred = predecessors(succ)
    seen, todo = set(goals), deque(goals)
    while todo:
        for p in pred[todo.popleft()]:
            if p not in seen:
                seen.add(p)
                todo.append(p)
    return seen
