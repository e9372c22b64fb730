"""Passes 3 and 5 of the assembler: symbol sets of general-purpose registers, then the
complete machine (core registers, materialized connections) and every initial memory.

Every check here is linear (or n log n) in the number of symbols: sets, not list scans.
"""

from __future__ import annotations

from neurovm.asm.checks import CMP_KEY, CMP_VAL, INPUT, Needs
from neurovm.asm.layout import NOT_NIL, YES_NIL, Layout
from neurovm.errors import NeurovmError
from neurovm.machine import Connection, MachineSpec, Register, Value, mov_name


class _SymbolSets:
    """Ordered symbol sets that grow without rescanning (a dict per register)."""

    def __init__(self, names):
        self.sets: dict[str, dict[str, None]] = {n: {} for n in names}

    def add(self, name: str, syms) -> bool:
        cur = self.sets[name]
        before = len(cur)
        cur.update(dict.fromkeys(syms))
        return len(cur) > before


def derive_symbols(spec: MachineSpec, puts: dict[str, set[str]], file: str,
                   seeds: dict[str, list[str]] | None = None) -> None:
    """Give every general-purpose register the union of what can flow into it (``seeds``:
    symbols a register needs whatever flows in, e.g. the heap's addresses)."""
    regs = spec.registers
    gp = [r.name for r in regs.values() if r.general_purpose]
    sets = _SymbolSets(gp)
    if "jmp" in sets.sets:
        sets.add("jmp", ["nil"])
    for r, syms in (seeds or {}).items():
        if r in sets.sets:
            sets.add(r, syms)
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
    conns += [Connection(f"jump_{r}", r, "ipt", kind="core") for r in sorted(needs.jumps_via)]
    conns += [Connection(f"__br{a}", "jmp", "ipt", kind="core") for a, _, _ in lay.branches]
    if needs.compared:
        conns.append(Connection("__cmt", CMP_KEY, CMP_VAL, plastic=True, kind="core"))
        needs.movs_used |= {(r, CMP_KEY) for r in needs.compared} | {(CMP_VAL, "jmp")}
        needs.puts.setdefault(CMP_VAL, set()).update(("eq", "ne"))
    if needs.heap:
        conns += [
            Connection("__heap", "hp", "hv", plastic=True, default="nil", kind="heap"),
            Connection("__ref", "hv", "hp", plastic=True, kind="heap"),
            Connection("__hnx", "hp", "hp", kind="heap"),
            Connection("__hpv", "hp", "hp", kind="heap"),
            Connection("__hfx", "__hf", "__hf", kind="heap"),
        ]
        needs.movs_used.add(("__hf", "hp"))
    conns += [Connection(f"{INPUT}_{r}", INPUT, r, kind="input") for r in needs.inputs]
    conns += list(spec.connections.values())
    for a, b in sorted(needs.movs_used):
        conns.append(Connection(mov_name(a, b), a, b, kind="mov"))
    for r in sorted(needs.puts):
        conns.append(Connection(f"put_{r}", "ipt", r, kind="put"))
    for r in sorted(needs.stashes):
        conns.append(Connection(f"stash_{r}", "spt", r, plastic=True, kind="stash"))
    seen: dict[str, Connection] = {}
    for c in conns:
        if c.name in seen:  # (a safety net: asm31 A1 names every mov pair apart)
            a = seen[c.name]
            raise NeurovmError(f"{file}: connection name {c.name!r} would stand for both"
                               f" {a.src} -> {a.dst} and {c.src} -> {c.dst}; rename one of"
                               " the registers")
        seen[c.name] = c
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
        if c.kind in ("mov", "input"):
            dst_syms = set(registers[c.dst].symbols or ())
            mem[c.name] = {s: s for s in registers[c.src].symbols or () if s in dst_syms}
        elif c.name.startswith("jump_"):  # label symbols -> their addresses
            mem[c.name] = {s: str(lay.labels[s]) for s in registers[c.src].symbols or ()
                           if s in lay.labels}
    for a, op, target in lay.branches:  # the flag decides: target, or on after the pad
        t, on = str(lay.labels[target]), str(a + 2)
        mem[f"__br{a}"] = {s: (t if (s == "eq") == (op == "jeq") else on)
                           for s in registers["jmp"].symbols or ()}
    if "__cmt" in mem:
        mem["__cmt"] = {s: "ne" for s in registers[CMP_KEY].symbols or ()}
    if "__heap" in mem:
        mem.update(heap_memories(registers))
    return mem


def heap_memories(registers: dict[str, Register]) -> dict[str, dict[str, Value]]:
    """Cells read nil until written; next/previous address (nil past either end); the
    allocator's free pointer runs h0, h1, ... and then ``full`` (where ``alloc`` faults)."""
    cells = [s for s in registers["__hf"].symbols or () if s != "full"]
    nxt = dict(zip(cells, [*cells[1:], "nil"]))
    return {
        "__heap": {s: "nil" for s in registers["hp"].symbols or ()},
        "__hnx": nxt,
        "__hpv": dict(zip(cells, ["nil", *cells[:-1]])),
        "__hfx": dict(zip(cells, [*cells[1:], "full"])),
    }


def machine_registers(registers: dict[str, Register], needs: Needs, heap_size: int | None) -> None:
    """The firmware's own layers: the comparison's key and result, the heap allocator,
    the input layer (its symbols: everything an ``in`` may deliver)."""
    if needs.compared:
        union: dict[str, None] = {}
        for r in needs.compared:
            union.update(dict.fromkeys(registers[r].symbols or ()))
        union.update(needs.compared_literals)
        registers[CMP_KEY] = Register(CMP_KEY, tuple(union))
        registers[CMP_VAL] = Register(CMP_VAL, ("ne", "eq"))
    if heap_size is not None:
        registers["__hf"] = Register("__hf", (*heap_cells(heap_size), "full"))
    if needs.inputs:
        union = {}
        for r in needs.inputs:
            union.update(dict.fromkeys(registers[r].symbols or ()))
        registers[INPUT] = Register(INPUT, tuple(union))


def heap_cells(size: int) -> list[str]:
    return [f"h{i}" for i in range(size)]
