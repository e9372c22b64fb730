"""Hypothesis strategies: random machines and random well-formed, halting programs.

A drawn program is assembly TEXT (declarations + code), so every case also exercises the
assembler. What makes the programs halt, by construction:

- routine ``f{i}`` only calls routines ``f{j}`` with ``j > i`` (the call graph is a DAG) ...
- ... except a *loop* routine, which calls itself, but only after ``rin`` has returned on
  ``cnt == nil`` or ``recall dec`` has moved ``cnt`` one step down its chain
  ``c{k} -> ... -> c0 -> nil``. Outside ``main`` nothing raises ``cnt`` (no ``put``,
  ``mov`` or ``recall start`` into it; a ``pop cnt`` only restores a value pushed in the
  same stretch of code), so recursion depth is bounded by the chain length;
- ``push``/``pop`` come in balanced brackets inside one routine, and no ``rin`` sits inside a
  bracket (its early return would leave the stashed frame on the stack);
- ``main`` holds no ``ret``/``rin`` (it was not called), and ends in ``halt``.

Faults remain possible, on purpose, and both machines must then fault at the same tick:
a recall of a key a connection without ``default`` leaves unbound, a ``mov`` of a symbol
the destination register lacks, a stack deeper than ``.stack``. The generator keeps them
rare (most connections have defaults or nearly total memories; most ``mov`` s are into a
register that holds every symbol of the source); ``test_nvm_vs_rvm`` asserts in aggregate
that most drawn programs halt normally.

A connection into the real-valued register binds every key (a real register has no codec,
so the NVM could not notice a recall of an unbound key there).

The instructions of issue 12 join in, halting by construction too:

- ``jmp L`` and ``cmp A B`` (B a register or a symbol of A) + ``jeq/jne L`` only jump *forward*, to a label later in the
  same block (same bracket level);
- a *jmp loop* ``top: cmp cnt zz; jeq end; recall dec; BODY; jmp top; end:`` runs while
  ``cnt`` is not nil (``zz`` holds nil), and BODY cannot raise ``cnt`` (it is not main's
  code: no ``put cnt``, no ``recall start``), so it ends within the chain's length;
- indirect calls ``put lab fJ; call lab`` (and, in main, ``recall pick; call lab`` with
  per-instance labels) and tail jumps ``put lab fJ; jmp lab`` keep the call graph a DAG;
- heap instructions on ``.heap N`` (``alloc`` past N cells, ``nxt``/``prv`` past the ends,
  ``drf`` of a symbol never ``ref``'d all fault, on both machines at the same tick);
- ``in REG`` reads a seeded input function (:class:`SeededInputs`);
- a second named program ``two`` (a second main block, ``.program two main2 REG=SYM``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hypothesis import strategies as st

SYMBOL_POOL = ("a", "b", "c", "d", "e", "f", "g")
Conn = tuple[str, str, bool, str | None]  # src, dst, plastic, default


@dataclass
class MachineDraft:
    """The declarations of a random machine, and what code may do with it."""

    symbols: dict[str, tuple[str, ...]]  # declared symbolic registers (cnt included)
    general: tuple[str, ...]  # general-purpose registers (jmp included)
    real: dict[str, int]  # real-valued register -> size
    chain: int  # length of the cnt chain c0..c{chain-1}; 0 means no cnt register
    mov_groups: list[tuple[str, ...]]
    connections: dict[str, Conn]  # name -> (src, dst, plastic, default)
    lines: list[str] = field(default_factory=list)  # the declaration text
    data_driven: bool = False  # branch on recalled data wherever possible (set by programs)
    heap: int = 0  # cells of the heap; 0: no heap
    labels: list[int] = field(default_factory=lambda: [0])  # a counter for fresh label names

    def fresh_label(self) -> str:
        self.labels[0] += 1
        return f"L{self.labels[0]}"

    @property
    def comparable(self) -> tuple[str, ...]:
        """Registers cmp may read."""
        return (*self.symbols, *self.general)

    @property
    def input_registers(self) -> tuple[str, ...]:
        return tuple(r for r in self.symbols if r not in ("cnt", "hp"))

    @property
    def data_registers(self) -> tuple[str, ...]:
        """Symbolic registers code may write with put/mov/pop (cnt only by recall dec)."""
        return tuple(r for r in (*self.symbols, *self.general) if r != "cnt")

    def literals(self, reg: str) -> tuple[str, ...]:
        """Symbols ``put`` may write into ``reg``."""
        if reg in self.symbols:
            return self.symbols[reg]
        return self.declared_symbols() + (("nil",) if reg == "jmp" else ())

    def declared_symbols(self) -> tuple[str, ...]:
        out: list[str] = []
        for name, syms in self.symbols.items():
            if name != "hp":
                out += [s for s in syms if s not in out]
        return tuple(out)

    def mov_pairs(self) -> list[tuple[str, str, bool]]:
        """(dst, src, safe) for every mov the groups allow; safe: dst holds all of src."""
        pairs = []
        for g in self.mov_groups:
            for dst in g:
                for src in g:
                    if dst == src or dst == "cnt":
                        continue
                    safe = dst in self.general or (
                        src in self.symbols and set(self.symbols[src]) <= set(self.symbols[dst])
                    )
                    pairs.append((dst, src, safe))
        return pairs


def _vector(draw, size: int) -> str:
    xs = draw(st.lists(st.integers(-1000, 1000), min_size=size, max_size=size))
    return "[" + ", ".join(f"{x / 1000:.3f}" for x in xs) + "]"


@st.composite
def machines(
    draw, real: bool | None = None, chain: bool | None = None, flag: bool = False
) -> MachineDraft:
    """A random machine: symbolic registers, general-purpose registers, mov groups and
    user connections (some plastic, some with ``default nil``), optionally a real-valued
    register fed by a connection holding random vectors and a ``cnt`` chain for loops
    (with ``dec`` down the chain and ``start`` to set it from data).

    ``flag`` makes sure some connection recalls into ``jmp`` and a chain, if any, has at
    least two links: what data-driven branches need.
    """
    lines: list[str] = []
    symbols: dict[str, tuple[str, ...]] = {}
    for i in range(draw(st.integers(1, 3))):
        syms = draw(st.lists(st.sampled_from(SYMBOL_POOL), min_size=1, max_size=5, unique=True))
        if draw(st.integers(0, 9)) < 8:  # most registers can hold nil
            syms.insert(draw(st.integers(0, len(syms))), "nil")
        symbols[f"s{i}"] = tuple(syms)
    has_chain = chain if chain is not None else draw(st.booleans())
    k = draw(st.integers(2 if flag else 1, 3)) if has_chain else 0
    if k:
        symbols["cnt"] = (*(f"c{j}" for j in range(k)), "nil")
    for name, syms in symbols.items():
        lines.append(f".register {name} {' '.join(syms)}")
        if draw(st.integers(0, 5)) == 0:  # a roomier layer than needed now and then
            size = 1 << max(0, (len(syms) - 1).bit_length())
            lines.append(f".codec {name} {size * 2}")
    general = tuple(f"r{i}" for i in range(draw(st.integers(0, 2))))
    for g in general:
        lines.append(f".register {g}")
    general = (*general, "jmp")  # the flag register is general purpose
    heap = draw(st.integers(4, 8)) if draw(st.booleans()) else 0
    if heap:  # the heap's registers: hp (addresses) and hv (general purpose)
        lines.append(f".heap {heap}")
        symbols["hp"] = (*(f"h{i}" for i in range(heap)), "nil")
        general = (*general, "hv")

    # mov groups: the general-purpose registers with some symbolic ones; sometimes a second
    # group of symbolic registers only
    sym_names = [r for r in symbols if r != "hp"]
    members = draw(
        st.lists(st.sampled_from(sym_names), min_size=1, max_size=len(sym_names), unique=True)
    )
    if "cnt" in symbols and "cnt" not in members:
        members.append("cnt")
    if heap and draw(st.booleans()):
        members.append("hp")
    groups = [tuple(draw(st.permutations([*general, *members])))]
    if len(sym_names) >= 2 and draw(st.booleans()):
        groups.append(
            tuple(draw(st.lists(st.sampled_from(sym_names), min_size=2, max_size=3, unique=True)))
        )
    for g in groups:
        lines.append(f".mov {' '.join(g)}")

    real_regs: dict[str, int] = {}
    has_real = real if real is not None else draw(st.integers(0, 2)) == 0
    if has_real:
        real_regs["jnt"] = draw(st.integers(1, 3))
        lines.append(f".real jnt {real_regs['jnt']}")

    conns: dict[str, Conn] = {}
    plain_syms = [s for s in symbols if s not in ("cnt", "hp")]
    keyable = [s for s in symbols if s != "hp"]  # cnt may be a key
    n_conns = draw(st.integers(1, 4))
    for i in range(n_conns):
        src = draw(st.sampled_from(keyable))
        dst = draw(st.sampled_from(plain_syms + [g for g in general if g != "hv"]))  # jmp: rin
        if flag and i == n_conns - 1 and not any(c[1] == "jmp" for c in conns.values()):
            dst = "jmp"
        plastic = draw(st.booleans())
        dst_has_nil = dst in general or "nil" in symbols[dst]
        default = "nil" if dst_has_nil and draw(st.booleans()) else None
        name = f"u{i}"
        conns[name] = (src, dst, plastic, default)
        words = [".connection", name, src, dst] + (["plastic"] if plastic else [])
        lines.append(" ".join(words + (["default", "nil"] if default else [])))
        values = (
            symbols[dst]
            if dst in symbols
            else draw(st.lists(st.sampled_from(SYMBOL_POOL), min_size=1, max_size=3, unique=True))
        )
        for key in symbols[src]:
            # without a default, leave few keys unbound: a recall of one is a fault
            if default is None and draw(st.integers(0, 19)) == 0:
                continue
            if default is not None and draw(st.booleans()):
                continue
            lines.append(f".memory {name} {key} {draw(st.sampled_from(values))}")
    if real_regs:
        src = draw(st.sampled_from(keyable))
        plastic = draw(st.booleans())
        conns["ik"] = (src, "jnt", plastic, None)
        lines.append(f".connection ik {src} jnt" + (" plastic" if plastic else ""))
        for key in symbols[src]:
            lines.append(f".memory ik {key} {_vector(draw, real_regs['jnt'])}")
    if k:
        lines.append(".register zz nil")  # a constant nil: jmp loops end on cmp cnt zz
        conns["dec"] = ("cnt", "cnt", False, "nil")
        lines.append(".connection dec cnt cnt default nil")
        for j in range(1, k):
            lines.append(f".memory dec c{j} c{j - 1}")
        # where a loop starts, as data (so batched instances recurse to different depths);
        # only main recalls it: anywhere else it could raise cnt and unbound the recursion
        src = draw(st.sampled_from(plain_syms))
        conns["start"] = (src, "cnt", False, "nil")
        lines.append(f".connection start {src} cnt default nil")
        for key in symbols[src]:
            if draw(st.booleans()):
                lines.append(f".memory start {key} c{draw(st.integers(0, k - 1))}")
    return MachineDraft(symbols, general, real_regs, k, groups, conns, lines, heap=heap)


# ---------------------------------------------------------------------- code


HEAP_DRAWS = ("alloc", "alloc", "nxt", "prv", "mem", "mem", "rem", "rem", "ref", "ref", "drf")
HEAP_CONFLICTS = {"alloc": ("alloc",), "nxt": ("nxt",), "prv": ("prv",), "mem": ("heap",),
                  "rem": ("heap",), "ref": ("ref",), "drf": ("ref",)}
HEAP_WRITES = {"alloc": ("hp",), "nxt": ("hp",), "prv": ("hp",), "mem": (), "rem": ("hv",),
               "ref": (), "drf": ("hp",)}


@st.composite
def data_tick(draw, m: MachineDraft, in_main: bool) -> str:
    """One tick of 1-3 data operations; no register written twice, no connection twice."""
    ops: list[str] = []
    written: set[str] = set()
    used: set[str] = set()
    movs = m.mov_pairs()
    safe_movs = [p for p in movs if p[2]]
    putable = list(m.data_registers) + (["cnt"] if in_main and m.chain else [])
    kinds = ["mov", "mov", "put", "recall", "recall", "store", "in"] + ["heap"] * (3 if m.heap else 0)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(kinds))
        if kind == "heap":
            op = draw(st.sampled_from(HEAP_DRAWS))
            if (op in ("nxt", "prv", "drf", "alloc") and "hp" in written) or (op == "rem" and "hv" in written) \
                    or any(o in used for o in HEAP_CONFLICTS[op]):
                continue
            ops.append(op)
            used.update(HEAP_CONFLICTS[op])
            written.update(HEAP_WRITES[op])
            continue
        if kind == "in":
            if not m.input_registers or draw(st.integers(0, 2)):
                continue
            reg = draw(st.sampled_from(m.input_registers))
            if reg in written or "in" in used:  # one input symbol per tick
                continue
            ops.append(f"in {reg}")
            written.add(reg)
            used.add("in")
            continue
        if kind == "mov" and movs:
            pool = safe_movs if safe_movs and draw(st.integers(0, 9)) else movs
            dst, src, _ = draw(st.sampled_from(pool))
            if dst in written:
                continue
            ops.append(f"mov {dst} {src}")
            written.add(dst)
        elif kind == "put":
            dst = draw(st.sampled_from(putable))
            if dst in written:
                continue
            lit = draw(st.sampled_from(m.literals(dst)))
            ops.append(f"put {dst} {lit}")
            written.add(dst)
        elif kind in ("recall", "store"):
            names = [
                c
                for c, (_, _, plastic, _) in m.connections.items()
                if (kind == "recall" or plastic) and (c != "start" or in_main)
            ]
            if not names:
                continue
            c = draw(st.sampled_from(names))
            dst = m.connections[c][1]
            if c in used or (kind == "recall" and dst in written):
                continue
            ops.append(f"{kind} {c}")
            used.add(c)
            if kind == "recall":
                written.add(dst)
    if not ops:
        reg = draw(st.sampled_from(m.data_registers))
        ops.append(f"put {reg} {draw(st.sampled_from(m.literals(reg)))}")
    return " | ".join(ops)


@st.composite
def body(
    draw,
    m: MachineDraft,
    routine: int,
    n_routines: int,
    in_main: bool,
    in_bracket: bool = False,
    depth: int = 0,
    max_items: int = 6,
) -> list[str]:
    """A straight-line block of statements for routine ``routine`` (-1 for main)."""
    out: list[str] = []
    jmp_sources = [r for g in m.mov_groups if "jmp" in g for r in g if r != "jmp"]
    flag_conns = [c for c, (_, dst, _, _) in m.connections.items() if dst == "jmp"]
    for _ in range(draw(st.integers(0, max_items))):
        kinds = ["data", "data", "data", "nop"]
        if routine + 1 < n_routines:
            kinds += ["call", "call", "icall"]
            if not in_main and not in_bracket:
                kinds += ["tail"]
        if not in_main and not in_bracket:
            kinds += ["rin"]
        if depth < 2:
            kinds += ["bracket", "skip", "cond"]
            if m.chain and not in_main:
                kinds += ["loop"]
        kind = draw(st.sampled_from(kinds))
        if kind in ("skip", "cond", "loop"):
            out += draw(jump_block(m, kind, routine, n_routines, in_main, in_bracket, depth))
        elif kind == "icall":
            out += [f"put lab f{draw(st.integers(routine + 1, n_routines - 1))}", "call lab"]
        elif kind == "tail":  # a tail jump: the routine jumped to returns to our caller
            out += [f"put lab f{draw(st.integers(routine + 1, n_routines - 1))}", "jmp lab"]
            break  # the rest of this block would be dead code
        elif kind == "data":
            out.append(draw(data_tick(m, in_main)))
        elif kind == "nop":
            out.append("nop")
        elif kind == "call":
            out.append(f"call f{draw(st.integers(routine + 1, n_routines - 1))}")
        elif kind == "rin":
            # return early when the flag is nil: set it from a register, a recall or a literal
            how = draw(st.sampled_from(("mov", "mov", "recall", "recall", "put", "none")))
            how = "recall" if m.data_driven and flag_conns else how
            if how == "mov" and jmp_sources:
                out.append(f"mov jmp {draw(st.sampled_from(jmp_sources))}")
            elif how == "recall" and flag_conns:
                out.append(f"recall {draw(st.sampled_from(flag_conns))}")
            elif how == "put":
                out.append(f"put jmp {draw(st.sampled_from(('nil',) + m.declared_symbols()))}")
            out.append("rin")
        else:
            reg = draw(st.sampled_from(list(m.data_registers) + (["cnt"] if m.chain else [])))
            inner = draw(body(m, routine, n_routines, in_main, True, depth + 1, max_items=3))
            out += [f"push {reg}", *inner, f"pop {reg}"]
    return out


@st.composite
def jump_block(draw, m: MachineDraft, kind: str, routine: int, n_routines: int, in_main: bool,
               in_bracket: bool, depth: int) -> list[str]:
    """A forward jump over a block, a comparison and a conditional forward jump, or a
    counted jmp loop (see the module docstring for why each ends)."""
    inner = draw(body(m, routine, n_routines, in_main and kind != "loop", in_bracket, depth + 1,
                      max_items=3))
    end = m.fresh_label()
    if kind == "skip":
        return [f"jmp {end}", *inner, f"{end}:"]
    if kind == "cond":
        a = draw(st.sampled_from(m.comparable))
        if a in m.symbols and draw(st.booleans()):  # against a literal symbol of a
            b = draw(st.sampled_from(m.symbols[a]))
        else:
            b = draw(st.sampled_from(m.comparable))
        return [f"cmp {a} {b}", f"{draw(st.sampled_from(('jeq', 'jne')))} {end}", *inner, f"{end}:"]
    top = m.fresh_label()
    return [f"{top}:", "cmp cnt zz", f"jeq {end}", "recall dec", *inner, f"jmp {top}", f"{end}:"]


class SeededInputs:
    """An input function for ``in REG``: a symbol of REG chosen from (seed, tick), so both
    machines (and reruns) see the same stream."""

    def __init__(self, program, seed: int):
        self.program, self.seed = program, seed

    def __call__(self, tick: int, register: str) -> str:
        syms = self.program.register(register).symbols
        return syms[(self.seed * 7919 + tick * 104729 + len(register)) % len(syms)]


@dataclass
class GenProgram:
    """A drawn program: its assembly text and the machine it declares."""

    text: str
    machine: MachineDraft
    starts: tuple[str | None, ...] = (None,)  # the named programs to start (None: default)

    @property
    def user_connections(self) -> tuple[str, ...]:
        return tuple(self.machine.connections)


@st.composite
def programs(
    draw,
    machine: st.SearchStrategy[MachineDraft] | None = None,
    stack: int | None = None,
    data_driven: bool = False,
) -> GenProgram:
    """A random well-formed program that halts (barring the rare fault, see module doc).

    ``data_driven`` programs take their branches from recalled data (``rin`` right after a
    recall into ``jmp``, loops started by ``recall start``), so that batched instances with
    different data follow different paths through the code.
    """
    if machine is None:
        machine = machines(chain=True if data_driven else None, flag=data_driven)
    m = draw(machine)
    m.data_driven = data_driven
    n = draw(st.integers(1, 4))
    # indirect calls: `lab` holds routine labels; `pick` chooses one from data
    pick_src = draw(st.sampled_from([r for r in m.symbols if r not in ("cnt", "hp")]))
    m.lines += [".register lab", f".connection pick {pick_src} lab default f0"]
    m.connections["pick"] = (pick_src, "lab", False, "f0")
    for key in m.symbols[pick_src]:
        if draw(st.booleans()):
            m.lines.append(f".memory pick {key} f{draw(st.integers(0, n - 1))}")
    routines: list[list[str]] = []
    for i in range(n):
        loop = m.chain > 0 and draw(st.integers(0, 1 if data_driven else 2)) == 0
        if loop:
            pre = draw(body(m, i, n, False, max_items=3))
            post = draw(body(m, i, n, False, max_items=2))
            code = ["mov jmp cnt", "rin", "recall dec", *pre, f"call f{i}", *post, "ret"]
        else:
            code = [*draw(body(m, i, n, False)), "ret"]
        routines.append([f"f{i}:"] + [f"    {s}" for s in code])
    main_code: list[str] = []
    for _ in range(draw(st.integers(1, 3))):
        if m.chain:
            how = "recall" if data_driven else draw(st.sampled_from(("put", "recall", "none")))
            if how == "put":
                main_code.append(f"put cnt c{draw(st.integers(0, m.chain - 1))}")
            elif how == "recall":
                main_code.append("recall start")
        main_code += draw(body(m, -1, n, True, max_items=4))
        if draw(st.integers(0, 3)) == 0:
            main_code += ["recall pick", "call lab"]
        else:
            main_code.append(f"call f{draw(st.integers(0, n - 1))}")
    main = ["main:"] + [f"    {s}" for s in main_code]

    blocks = [main, *routines]
    starts: tuple[str | None, ...] = (None,)
    if draw(st.integers(0, 2)) == 0:  # a second named program with a preset register
        main2 = [*draw(body(m, -1, n, True, max_items=4)), f"call f{draw(st.integers(0, n - 1))}"]
        blocks.append(["main2:"] + [f"    {s}" for s in main2] + ["    halt"])
        reg = draw(st.sampled_from([r for r in m.symbols if r not in ("cnt", "hp")]))
        m.lines += [".program main main",
                    f".program two main2 {reg}={draw(st.sampled_from(m.symbols[reg]))}"]
        starts = (None, "two")
    if draw(st.booleans()):  # main need not come first: execution starts at `main`
        blocks = draw(st.permutations(blocks))
    if blocks[-1] is not main or draw(st.booleans()):
        main.append("    halt")  # else the assembler's appended halt ends main
    decl = list(m.lines)
    depth = stack if stack is not None else draw(st.sampled_from((12, 16, 24)))
    decl.append(f".stack {depth}")
    text_lines = ["; generated by tests/strategies.py", *decl, ""]
    for blk in blocks:
        text_lines += blk
        text_lines.append("")
    if draw(st.booleans()):  # comments in odd places must not matter
        i = draw(st.integers(0, len(text_lines) - 1))
        text_lines[i] = text_lines[i] + "   # a comment"
    return GenProgram("\n".join(text_lines) + "\n", m, starts)


@st.composite
def instance_memories(draw, program, connections: tuple[str, ...]) -> dict[str, dict]:
    """Per-instance data for user connections of an assembled ``program``: key -> value pairs
    drawn from the registers' final symbol sets (random vectors for a real destination)."""
    out: dict[str, dict] = {}
    for name in connections:
        c = program.connection(name)
        if c.name == "dec":  # the loop chain stays as declared: it bounds recursion
            continue
        src, dst = program.register(c.src), program.register(c.dst)
        if name == "start" or c.dst == "jmp":  # what the branches depend on: bind it all
            keys = list(src.symbols)
        else:
            keys = draw(
                st.lists(st.sampled_from(src.symbols), max_size=len(src.symbols), unique=True)
            )
        pairs: dict = {}
        for k in keys:
            if dst.real:
                xs = draw(st.lists(st.integers(-1000, 1000), min_size=dst.size, max_size=dst.size))
                pairs[k] = tuple(x / 1000 for x in xs)
            else:
                pairs[k] = draw(st.sampled_from(dst.symbols))
        if pairs:
            out[name] = pairs
    return out
