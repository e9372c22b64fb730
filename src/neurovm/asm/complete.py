"""Passes 3 and 5 of the assembler: symbol sets of general-purpose registers, then the
complete machine (core registers, materialized connections) and every initial memory.

Every check here is linear (or n log n) in the number of symbols: sets, not list scans.
"""

from __future__ import annotations

from neurovm.asm.checks import Needs
from neurovm.asm.layout import NOT_NIL, YES_NIL, Layout
from neurovm.errors import NeurovmError
from neurovm.machine import Connection, MachineSpec, Register, Value


class _SymbolSets:
    """Ordered symbol sets that grow without rescanning (a dict per register)."""

    def __init__(self, names):
        self.sets: dict[str, dict[str, None]] = {n: {} for n in names}

    def add(self, name: str, syms) -> bool:
        cur = self.sets[name]
        before = len(cur)
        cur.update(dict.fromkeys(syms))
        return len(cur) > before


def derive_symbols(spec: MachineSpec, puts: dict[str, set[str]], file: str) -> None:
    """Give every general-purpose register the union of what can flow into it."""
    regs = spec.registers
    gp = [r.name for r in regs.values() if r.general_purpose]
    sets = _SymbolSets(gp)
    if "jmp" in sets.sets:
        sets.add("jmp", ["nil"])
    for r, lits in puts.items():
        if r in sets.sets:
            sets.add(r, sorted(lits))
    for c in spec.connections.values():
        if c.dst in sets.sets:
            vals = [v for v in spec.memories.get(c.name, {}).values() if isinstance(v, str)]
            if c.default is not None:
                vals.append(c.default)
            sets.add(c.dst, vals)
    changed = True
    while changed:  # a fixed point over the mov groups
        changed = False
        for g in spec.mov_groups:
            for a in g:
                if a not in sets.sets:
                    continue
                for b in g:
                    if b != a:
                        syms = regs[b].symbols if regs[b].symbols is not None else sets.sets.get(b, {})
                        changed |= sets.add(a, syms)
    for name, syms in sets.sets.items():
        if not syms:
            raise NeurovmError(
                f"{file}: general-purpose register {name!r} can never hold a symbol;"
                " give it symbols or put it in a .mov group"
            )
        regs[name] = Register(name, tuple(syms), size=regs[name].size)


def core_connections(lay: Layout, needs: Needs, spec: MachineSpec, file: str) -> list[Connection]:
    """The machine's own connections, the user's, and the materialized mov/put/stash ones,
    in gate order."""
    conns = [
        Connection("inc", "ipt", "ipt", kind="core"),
        Connection("call", "ipt", "ipt", kind="core"),
        Connection("ret", "spt", "ipt", plastic=True, kind="core"),
        Connection("push", "spt", "spt", kind="core"),
        Connection("pop", "spt", "spt", kind="core"),
    ]
    if "rin" in lay.firmware:
        conns.append(Connection("rin", "jmp", "ipt", kind="core"))
    conns += list(spec.connections.values())
    for a, b in sorted(needs.movs_used):
        conns.append(Connection(f"mov_{a}_{b}", a, b, kind="mov"))
    for r in sorted(needs.puts):
        conns.append(Connection(f"put_{r}", "ipt", r, kind="put"))
    for r in sorted(needs.stashes):
        conns.append(Connection(f"stash_{r}", "spt", r, plastic=True, kind="stash"))
    seen: set[str] = set()
    for c in conns:
        if c.name in seen:
            raise NeurovmError(f"{file}: connection name {c.name!r} clashes with a core connection")
        seen.add(c.name)
    return conns


def core_memories(lay: Layout, registers: dict[str, Register], conns: list[Connection],
                  stack_depth: int) -> dict[str, dict[str, Value]]:
    """The associations of the machine's own connections: inc, push/pop, call targets, the
    rin firmware's dispatch, put literals, mov identities."""
    n = len(lay.code)
    mem: dict[str, dict[str, Value]] = {c.name: {} for c in conns}
    mem["inc"] = {str(a): str(a + 1) for a in range(n)}
    mem["push"] = {str(s): str(s + 1) for s in range(stack_depth)}
    mem["pop"] = {str(s): str(s - 1) for s in range(1, stack_depth + 1)}
    for a, target in lay.calls:  # keyed one address later (eq. 9's timing)
        mem["call"][str(a + 1)] = str(lay.labels[target])
    if "rin" in lay.firmware:
        yes, no = str(lay.labels[YES_NIL]), str(lay.labels[NOT_NIL])
        mem["rin"] = {s: (yes if s == "nil" else no) for s in registers["jmp"].symbols or ()}
    for a, r, lit in lay.put_lits:
        mem[f"put_{r}"][str(a + 1)] = lit
    for c in conns:
        if c.kind == "mov":
            dst_syms = set(registers[c.dst].symbols or ())
            mem[c.name] = {s: s for s in registers[c.src].symbols or () if s in dst_syms}
    return mem
