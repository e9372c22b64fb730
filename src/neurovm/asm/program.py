"""The assembler's output: a complete machine, its program memory and all initial memories.

Timing model (paper eq. 9, taken literally). The gate layer is recalled from the instruction
pointer one tick ahead of the layers it gates::

    gts(t+1) = step(W_exe ipt(t))
    v_r(t+1) = sigma(sum_C u_C(t) W_C v_q(t))        (held when no recall gate into r is open)
    W_C(t+1) = W_C(t) + l_C(t) H(W_C, v_q(t), v_r(t))

so the gate pattern stored at program address ``a`` acts in the tick *after* ``ipt`` held
``a``, while ``ipt`` already holds the next address. Consequences the assembler handles:

- a literal ``put`` at address ``a`` is keyed by ``a + 1`` (the ``ipt`` value when it acts),
  and so is the ``call`` target of a call at ``a``;
- after any jump, the gates of the address the jump left from act once more: that address
  is a pad that only increments (the "extra program addresses" of paper §3.3);
- a call stores the return address ``a + 1`` (its pad) in ``ret``; a return lands there.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

from neurovm.errors import NeurovmError, show
from neurovm.machine import Connection, MachineSpec, Register, Value

LISTING_SOURCE_MAX = 72  # characters of a source line `neurovm asm` shows
LISTING_NOTE_MAX = 40  # and of a note (`call LABEL` holds the label), cut with "…" past it


def _cut(text: str, width: int | None) -> str:
    """``text`` cut to ``width`` characters, its last one "…" where it is longer."""
    return text if width is None or len(text) <= width else text[:width - 1] + "…"


@dataclass(frozen=True)
class SourceLoc:
    file: str
    line: int
    col: int
    text: str

    def __str__(self) -> str:  # (an odd file name quoted, as every message does: fuzz18 C2)
        from neurovm.errors import show_path

        return f"{show_path(self.file)}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Instruction:
    """The gate pattern at one program address (one row of ``exe``)."""

    recalls: tuple[str, ...] = ()  # connections whose recall gate is open
    stores: tuple[str, ...] = ()  # connections whose storage gate is open
    halt: bool = False
    loc: SourceLoc | None = None
    note: str = ""  # what this address is for, e.g. "call free_spot", "pad", "ret 1/2"

    @property
    def gate_names(self) -> tuple[str, ...]:
        names = list(self.recalls) + [f"{s}(store)" for s in self.stores]
        if self.halt:
            names.append("halt")
        return tuple(sorted(names))


@dataclass(frozen=True)
class Start:
    """A named program of the network: where it starts and what its registers hold then."""

    name: str
    entry: int  # program address
    presets: dict[str, str] = field(default_factory=dict)  # register -> symbol at tick 0


@dataclass
class Program:
    """An assembled program together with the machine it runs on.

    ``memories`` holds every initial key-value association of every connection (the machine's
    own, the program's ``inc``/``call``/``put``/``rin``/``push``/``pop``/``mov`` tables and the
    connections' defaults). ``exe`` is not among them: it is ``code``.
    """

    machine: MachineSpec
    code: tuple[Instruction, ...]
    labels: dict[str, int]
    entry: int
    memories: dict[str, dict[str, Value]]
    connections: tuple[Connection, ...]  # materialized, in gate order
    registers: tuple[Register, ...]  # all registers with their final symbol sets
    source_file: str = "<program>"
    boot: Instruction = field(default_factory=lambda: Instruction(recalls=("inc",), note="boot"))
    starts: dict[str, Start] = field(default_factory=dict)  # named programs (.program)
    default_start: str = "main"

    def start(self, name: str | None = None) -> Start:
        """The named program (None: the default one); NeurovmError if there is none."""
        name = self.default_start if name is None else name
        if not isinstance(name, str):  # (prog33 X2: ['main'] was "unhashable type: 'list'")
            raise TypeError(f"a program name must be a string or None, got {show(name)}")
        if name in self.starts:
            return self.starts[name]
        if name == self.default_start:
            return Start(name, self.entry)
        # (valid21 C2: the default program, from its label, is a name too)
        known = ", ".join(sorted({*self.starts, self.default_start})) or "none declared"
        raise NeurovmError(f"{self.source_file}: no program named {show(name)} "
                           f"(programs: {known})")

    @property
    def gates(self) -> tuple[str, ...]:
        """Names of the gts neurons: recall gates, storage gates, halt."""
        rec = [c.name for c in self.connections]
        sto = [f"{c.name}(store)" for c in self.connections]
        return tuple(rec + sto + ["halt"])

    def register(self, name: str) -> Register:
        for r in self.registers:
            if r.name == name:
                return r
        raise _unknown("register", name, self.registers, self.source_file)

    @functools.cached_property
    def connections_by_name(self) -> dict[str, Connection]:
        """Each connection by its name, made once (the capacity rules look up the ones every
        address recalls)."""
        return {c.name: c for c in self.connections}

    def connection(self, name: str) -> Connection:
        for c in self.connections:
            if c.name == name:
                return c
        raise _unknown("connection", name, self.connections, self.source_file)

    @property
    def learned_connections(self) -> tuple[Connection, ...]:
        """The program's own plastic connections (user and heap), whose memories both
        machines report at the end of a run; the firmware's (return addresses, stashes,
        ``cmp``'s table) are not among them."""
        return tuple(c for c in self.connections if c.plastic and c.kind in ("user", "heap"))

    @property
    def symbolic_registers(self) -> tuple[Register, ...]:
        return tuple(r for r in self.registers if not r.real)

    def listing(self, aligned: bool = False) -> str:
        """Address, source line and gates of every program address. ``aligned`` (what
        ``neurovm asm`` prints): the source column as wide as its widest line, up to
        LISTING_SOURCE_MAX characters (a longer line is cut with "…"), so the note and gates
        line up; the plain listing (44 columns) is also what a machine's fingerprint
        hashes, so it stays as it is."""
        by_addr: dict[int, list[str]] = {}
        for name, a in self.labels.items():
            by_addr.setdefault(a, []).append(name)
        rows = []
        for a, ins in enumerate(self.code):
            label = " ".join(f"{n}:" for n in by_addr.get(a, []))
            src = f"{ins.loc.line:4d}  {ins.loc.text.strip()}" if ins.loc else "      "
            rows.append((a, label, src, ins))
        width, labels, notes = 44, 16, 14
        if aligned and rows:  # (a tab as spaces: a column holds its width, valid27)
            rows = [(a, label, src.expandtabs(8), ins) for a, label, src, ins in rows]
            width = min(max(len(r[2]) for r in rows), LISTING_SOURCE_MAX)
            rows = [(a, label, src if len(src) <= width else src[:width - 1] + "…", ins)
                    for a, label, src, ins in rows]
            # (expl31 X4: a label of 16 characters or more ran into a line number of 1000 or
            # more, `x:1004  put`, and a note of 15 ran into the gates, `ret 1/2 inc pop`)
            labels = max(labels, *(len(r[1]) + 2 for r in rows))
            notes = min(max(notes, *(len(r[3].note) + 1 for r in rows)), LISTING_NOTE_MAX + 1)
        cut = notes - 1 if aligned else None  # (the plain listing: notes whole, as hashed)
        return "\n".join(
            f"{a:5d}  {label:<{labels}s}{src:<{width}s} {_cut(ins.note, cut):<{notes}s} "
            f"{' '.join(ins.gate_names)}" for a, label, src, ins in rows)


def _unknown(what: str, name: object, items: tuple, source: str) -> ValueError:
    """(api35 X8: a bare KeyError 'zz' from Program.register and .connection, and so from
    CompiledNVM.encode_value, compile_memory and decode_memory.)"""
    names = [x.name for x in items]
    known = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return ValueError(f"{show(name)} is not a {what} of {source} ({what}s: {known or 'none'})")
