"""Execution traces shared by both machines, and their comparison.

Row ``t`` of a trace is the machine state at tick ``t``: every register's symbol (a tuple of
floats for real-valued registers) and the gates open at that tick. A machine that halts at
tick ``T`` has ``T + 1`` rows (the last shows the ``halt`` gate) and ``ticks == T``.
Standard library only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from neurovm.asm.program import Program
from neurovm.errors import NeurovmError, show
from neurovm.limits import checked_bool, checked_count, checked_seed, checked_tolerance  # noqa: F401
from neurovm.machine import Value

UNDECODABLE = "?"
DEFAULT_MAX_TICKS = 100_000


@dataclass
class Trace:
    registers: tuple[str, ...]
    rows: list[tuple[tuple[Value, ...], tuple[str, ...]]] = field(default_factory=list)
    outcome: str = "halt"  # halt | fault | limit
    message: str = ""

    @property
    def ticks(self) -> int:
        return len(self.rows) - 1

    def value(self, tick: int, register: str) -> Value:
        """``register``'s symbol at ``tick`` (0 to ``len(rows) - 1``; fuzz28 F1: 2**63 gave a
        bare IndexError from the rows list)."""
        import numbers

        if isinstance(tick, bool) or not isinstance(tick, numbers.Integral):
            raise TypeError(f"tick must be an integer, got {show(tick)}")
        if not 0 <= tick < len(self.rows):
            raise IndexError(f"tick {tick} is not in the trace: it has {len(self.rows)} rows "
                             f"(ticks 0 to {len(self.rows) - 1})")
        if register not in self.registers:
            raise ValueError(f"register {show(register)} is not in the trace")
        return self.rows[int(tick)][0][self.registers.index(register)]

    def to_json(self, program=None) -> dict:
        """Rows of ``tick``, ``values`` and ``gates``; given the ``program`` that ran, also
        ``source``: the line whose gates act at that tick (as :func:`format_table` shows it)."""
        if program is not None and not isinstance(program, Program):
            raise TypeError(f"program must be a Program or None, got {show(program)}")
        rows = []
        for t, (vals, g) in enumerate(self.rows):
            row = {"tick": t, "values": [list(v) if isinstance(v, tuple) else v for v in vals],
                   "gates": list(g)}
            if program is not None:
                row["source"] = source_at(self, program, t)
            rows.append(row)
        return {"registers": list(self.registers), "rows": rows, "outcome": self.outcome,
                "message": self.message}

    @classmethod
    def from_json(cls, data: object) -> Trace:
        """The trace :meth:`to_json` wrote (parsed JSON; a row's ``tick`` is checked, its
        ``source`` dropped): equal to it, real values tuples again, a ``null`` in one NaN
        (trace32 X5: nothing read a written trace back for :func:`first_divergence`)."""
        def fail(why: str) -> ValueError:
            return ValueError(f"not a trace as Trace.to_json writes it: {why}")

        if not isinstance(data, dict) or not {"registers", "rows"} <= set(data):
            raise TypeError(f"data must be a dict with registers and rows, got {show(data)}")
        regs, rows = data["registers"], data["rows"]
        if not (isinstance(regs, list) and all(isinstance(r, str) for r in regs)):
            raise fail(f"registers {show(regs)}")
        if "start" in data or not isinstance(rows, list):  # (`neurovm trace --json`)
            raise fail("a window of rows (neurovm trace --start/--ticks), not a whole trace")
        if len(set(regs)) != len(regs) or not rows:  # (api35 X3: both were taken)
            raise fail(f"register {next(r for r in regs if regs.count(r) > 1)!r:.40} twice"
                       if rows else "no rows (a run's trace holds tick 0 at least)")
        tr = cls(tuple(regs), outcome=data.get("outcome", "halt"), message=data.get("message", ""))
        if tr.outcome not in ("halt", "fault", "limit") or not isinstance(tr.message, str):
            raise fail(f"outcome {show(tr.outcome)}, message {show(tr.message)}")
        for t, row in enumerate(rows):
            vals = row.get("values") if isinstance(row, dict) else None
            gates = row.get("gates") if isinstance(row, dict) else None
            tick = row.get("tick", t) if isinstance(row, dict) else None  # (api35 X3: not
            if (not isinstance(vals, list) or len(vals) != len(regs) or type(tick) is not int
                    or tick != t  # True for tick 1, nor 1.0)
                    or not (isinstance(gates, list) and all(isinstance(g, str) for g in gates))):
                raise fail(f"row {t} {show(row)}")
            tr.rows.append((tuple(_json_value(v, t) for v in vals), tuple(gates)))
        return tr


def _json_value(v: object, t: int | None = None) -> Value:
    """One value of a written trace's row ``t`` (None: of written memories, as `run --json`
    prints them): a symbol, or a list of numbers (``null``: a NaN or an infinity, which JSON
    cannot hold) read back as a tuple of floats."""
    if isinstance(v, (str, tuple)):
        return v
    if isinstance(v, list) and all(x is None or (isinstance(x, (int, float))
                                                 and not isinstance(x, bool)) for x in v):
        return tuple(math.nan if x is None else float(x) for x in v)
    if t is None:
        raise ValueError(f"memories: {show(v)} is neither a symbol nor a vector")
    raise ValueError(f"not a trace as Trace.to_json writes it: row {t} holds {show(v)}")


@dataclass
class RunResult:
    """What one run of a machine produced (shared by RVM and NVM runs of one instance)."""

    ticks: int
    outcome: str  # halt | fault | limit
    message: str
    final: dict[str, Value]  # register -> symbol (tuple for real registers)
    memories: dict[str, dict[str, Value]] = field(default_factory=dict)  # plastic ones, decoded
    trace: Trace | None = None
    outputs: dict[str, list[tuple[int, Value]]] = field(default_factory=dict)
    seconds: float = 0.0


#: What the environment feeds ``in REG``: symbols in order, or a function
#: ``(tick, register) -> symbol`` (None: nothing left).
InputSource = Iterable[str] | Callable[[int, str], "str | None"]


def check_input_source(source: object) -> None:
    """``inputs=`` of a run: None, symbols in order (an iterable) or a function ``(tick,
    register) -> symbol``; a str (iterated, a character a tick), a dict (its keys) or a
    number is a TypeError naming it (fuzz17 B2, fuzz18 B1)."""
    from collections.abc import Mapping

    if isinstance(source, (str, bytes, Mapping)):
        raise TypeError("inputs must be the symbols in order (a list) or a function "
                        f"(tick, register) -> symbol, not a {type(source).__name__}"
                        + (": split it, e.g. 'a b'.split()" if isinstance(source, (str, bytes)) else ""))
    if source is not None and not callable(source):
        try:  # (fuzz28 F1: a 0-d torch tensor has __iter__ but cannot be iterated)
            iter(source)  # type: ignore[call-overload]
        except TypeError:
            raise TypeError("inputs must be the symbols in order (a list) or a function "
                            f"(tick, register) -> symbol, got {show(source)}") from None


class InputStream:
    """The environment's side of ``in REG``: asked for a symbol at the tick ``in`` acts."""

    def __init__(self, source: InputSource | None = None):
        check_input_source(source)
        self._fn = source if callable(source) else None
        self._it = None if callable(source) else iter(  # (api35 X1: not `source or ()`, an
            () if source is None else source)  # array's truth value)
        self.consumed: list[tuple[int, str, str]] = []  # (tick, register, symbol)
        self.dry: tuple[int, str] | None = None  # where it first had no symbol to give

    def next(self, tick: int, register: str) -> str | None:
        if self._fn is not None:
            sym = self._fn(tick, register)
        else:
            sym = next(self._it, None)  # type: ignore[arg-type]
        sym = str(sym) if isinstance(sym, str) else sym  # (api35 X1: not numpy's str_)
        if sym is not None:
            self.consumed.append((tick, register, sym))
        elif self.dry is None:
            self.dry = (tick, register)
        return sym

    def dry_fault(self, fault_tick: int) -> str | None:
        """The RVM's message for a run that faulted at ``fault_tick`` after the stream ran
        dry (fuzz24 B2: the NVM said "register 'r0' undecodable"), else None."""
        if self.dry is None or self.dry[0] > fault_tick:
            return None
        return f"tick {self.dry[0]}: no input left for {self.dry[1]!r}"


def checked_outputs(program: Program, outputs) -> tuple[str, ...]:
    """``outputs`` of a run (NVM or RVM) as register names of ``program`` (fuzz22 C1, fuzz28
    A1: "out" was split into 'o', 'u', 't', and an unknown name gave an empty list)."""
    if isinstance(outputs, (str, bytes)) or not isinstance(outputs, Iterable):
        raise TypeError(f"outputs must be a sequence of register names, got {show(outputs)}")
    try:
        outputs = tuple(outputs)  # (a generator is read once)
    except TypeError:  # (fuzz28 F1: a 0-d torch tensor)
        raise TypeError(f"outputs must be a sequence of register names, got {show(outputs)}") from None
    if not all(isinstance(r, str) for r in outputs):
        raise TypeError(f"outputs must be a sequence of register names, got {show(outputs)}")
    names = {r.name for r in program.registers}
    if unknown := [r for r in outputs if r not in names]:
        raise ValueError(f"outputs: {show(unknown[0])} is not a register of the program")
    return outputs


def check_input(program: Program, register: str, symbol: str) -> None:
    """An input symbol must be one the register can hold (a user error otherwise)."""
    # (api35 X1: a row of a 2-D array compared element-wise, numpy's "truth value ... ambiguous")
    if not isinstance(symbol, str) or symbol not in program.register(register).symbols:  # type: ignore[operator]
        raise NeurovmError(f"input {show(symbol)} for register {register!r} is not one of its "
                           "symbols")


def check_inputs(program: Program, symbols: Iterable[str]) -> None:
    """Before a run: every symbol given must be one some register that ``in`` reads can
    hold, so an input no ``in`` could ever accept is refused before anything is built."""
    readers = sorted({c.dst for c in program.connections if c.kind == "input"})
    known = {s for r in readers for s in program.register(r).symbols or ()}
    for sym in symbols:
        if not isinstance(sym, str) or sym not in known:  # (api35 X1: a list was unhashable)
            where = (f"a symbol of {', '.join(readers)} (the registers `in` reads)" if readers
                     else "read: the program has no `in` instruction")
            raise NeurovmError(f"input {show(sym)} is not {where}")


def initial_symbol(symbols: tuple[str, ...]) -> str:
    """Registers start out holding ``nil`` when they have it, else their first symbol."""
    return "nil" if "nil" in symbols else symbols[0]


def initial_state(program: Program, start: str | None = None) -> dict[str, Value]:
    """Register contents at tick 0 of the named program (None: the default one): ``nil``
    or the first symbol, the program's presets, ipt at its entry, the stack empty."""
    st = program.start(start)
    state: dict[str, Value] = {}
    for r in program.registers:
        if r.real:
            state[r.name] = (0.0,) * (r.size or 0)
        elif r.name == "ipt":
            state[r.name] = str(st.entry)
        elif r.name == "spt":
            state[r.name] = "0"
        else:
            state[r.name] = st.presets.get(r.name, initial_symbol(r.symbols or ()))
    return state


def _same(a: Value, b: Value, atol: float) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(
            math.isclose(x, y, rel_tol=atol, abs_tol=atol) for x, y in zip(a, b)
        )
    return a == b


def _fmt(v: Value) -> str | list[float]:
    return [round(x, 6) for x in v] if isinstance(v, tuple) else v


def first_divergence(expected: Trace, got: Trace, atol: float = 1e-4) -> dict | None:
    """The first (tick, register, expected, got) where two traces differ, or None.

    Real-valued registers compare within ``atol``, absolute or relative to the larger value
    (float32 holds 4097.3 as 4097.2998: the same number, fuzz16 B2). Different lengths diverge at the first tick
    one trace lacks (register ``"ticks"``); different outcomes at the end (``"outcome"``).
    """
    if not (isinstance(expected, Trace) and isinstance(got, Trace)):  # (fuzz16 B1)
        raise TypeError(f"first_divergence compares two Traces, got {type(expected).__name__} "
                        f"and {type(got).__name__}")
    atol = checked_tolerance(atol)
    check_same_registers(expected.registers, got.registers)
    for t, (row_e, row_g) in enumerate(zip(expected.rows, got.rows)):
        for name, a, b in zip(expected.registers, row_e[0], row_g[0]):
            if not _same(a, b, atol):
                return {"tick": t, "register": name, "expected": _fmt(a), "got": _fmt(b)}
        if row_e[1] != row_g[1]:
            return {"tick": t, "register": "gts", "expected": list(row_e[1]), "got": list(row_g[1])}
    if len(expected.rows) != len(got.rows):
        t = min(len(expected.rows), len(got.rows))
        return {"tick": t, "register": "ticks", "expected": expected.ticks, "got": got.ticks}
    if expected.outcome != got.outcome:
        return {"tick": expected.ticks, "register": "outcome",
                "expected": expected.outcome, "got": got.outcome}
    return None


def check_same_registers(expected: tuple[str, ...], got: tuple[str, ...]) -> None:
    """Two traces compare column by column: they must hold the same registers in the same
    order, else a ValueError naming the first that differs (B30-A6: a trace lacking a
    register was called equal, and one in another order parted at a register it held)."""
    if tuple(expected) == tuple(got):
        return
    i = next((i for i, (a, b) in enumerate(zip(expected, got)) if a != b),
             min(len(expected), len(got)))
    a = show(expected[i]) if i < len(expected) else "nothing"
    b = show(got[i]) if i < len(got) else "nothing"
    raise ValueError(f"the traces hold different registers (column {i}: {a} against {b}): "
                     "compare traces of one program")


def first_memory_divergence(expected: dict, got: dict, atol: float = 1e-4) -> dict | None:
    """The first (connection, key, expected, got) where two runs' final plastic memories
    differ (``RunResult.memories``), or None (valid29 F2: a key never stored read back
    another symbol on the NVM, with every tick's registers equal). A key missing on one side
    holds nothing there (``None``), a real table's the zero vector (an unset key recalls ~0:
    either side's, trace32 X1: a vector under a key only ``got`` held was never compared);
    real vectors compare as :func:`first_divergence`'s."""
    from collections.abc import Mapping

    for what, mem in (("expected", expected), ("got", got)):  # (a RunResult, a list: None)
        if not (isinstance(mem, Mapping) and all(isinstance(t, Mapping) for t in mem.values())):
            raise TypeError(f"{what} must be a run's memories (RunResult.memories: connection "
                            f"-> key -> value), got {show(mem)}")
    atol = checked_tolerance(atol)
    for name in sorted(set(expected) | set(got)):  # (lists: memories read back from JSON)
        a, b = ({k: _json_value(v) for k, v in m.get(name, {}).items()} for m in (expected, got))
        real = next((len(v) for v in (*a.values(), *b.values()) if isinstance(v, tuple)), None)
        for k in sorted(set(a) | set(b)):
            x, y = a.get(k), b.get(k)
            if real is not None:  # (an unset real key holds the zero vector)
                zero = (0.0,) * real
                if _same(zero if x is None else x, zero if y is None else y, atol):
                    continue
            if not (x is not None and y is not None and _same(x, y, atol)) and x != y:
                return {"connection": name, "key": k, "expected": None if x is None else _fmt(x),
                        "got": None if y is None else _fmt(y)}
    return None


def source_at(trace: Trace, program: Program, t: int) -> str:
    """The source of the instruction whose gates act at tick ``t`` (read from ``ipt`` at
    t - 1): ``LINE: TEXT``, the firmware's note, ``boot`` at tick 0, or "" where ``ipt``
    holds no address."""
    if t == 0:
        return "boot"
    prev = trace.rows[t - 1][0][trace.registers.index("ipt")]
    try:
        ins = program.code[int(prev)]
    except (ValueError, IndexError):
        return ""
    return f"{ins.loc.line}: {ins.loc.text.strip()}" if ins.loc else ins.note


def signed(x: float, digits: int = 2) -> str:
    """``x`` as ``+0.00`` text, a value that rounds to zero always ``+`` (prob30 A2: the
    NVM's -4e-9 showed as -0.00 beside the RVM's +0.00 on equal traces)."""
    return f"{x if round(x, digits) != 0 else 0.0:+.{digits}f}"


def format_table(trace: Trace, program: Program, start: int = 0, ticks: int = 10,
                 registers: tuple[str, ...] | None = None) -> str:
    """Register symbols and open gates tick by tick, as in the paper's Figure 7C."""
    if not isinstance(trace, Trace):  # (fuzz28 F1: AttributeError deep inside)
        raise TypeError(f"trace must be a Trace, got {show(trace)}")
    if not isinstance(program, Program):
        raise TypeError(f"program must be a Program, got {show(program)}")
    start = checked_count(start, "start")  # (fuzz24 B1: -5 printed the trace's last rows)
    ticks = checked_count(ticks, "ticks", 1)
    if isinstance(registers, str) or not (registers is None or (
            isinstance(registers, (list, tuple)) and all(isinstance(r, str) for r in registers))):
        raise TypeError(f"registers must be a list of register names, got {registers!r:.40}")
    if start > trace.ticks:  # (expl31 X9: a table of no rows; the command line refuses it)
        raise ValueError(f"start {start} is past the trace's last tick ({trace.ticks})")
    if registers is not None and not registers:  # (expl31 X9: [] showed every register)
        raise ValueError("registers: name at least one register (None: all of them)")
    if odd := [r for r in registers or () if r not in trace.registers]:
        raise ValueError(f"registers: {odd[0]!r:.40} is not in the trace; it has "
                         f"{', '.join(trace.registers)}")
    regs = registers or tuple(r for r in trace.registers)
    idx = [trace.registers.index(r) for r in regs]
    end = min(len(trace.rows), start + ticks)
    cells = []
    for t in range(start, end):
        vals, gates = trace.rows[t]
        row = [str(t)]
        for i in idx:
            v = vals[i]
            row.append(" ".join(map(signed, v)) if isinstance(v, tuple) else str(v))
        row.append(" ".join(gates))
        row.append(source_at(trace, program, t))
        cells.append(row)
    head = ["tick", *regs, "open gates", "source"]
    widths = [max(len(head[j]), *(len(r[j]) for r in cells)) if cells else len(head[j])
              for j in range(len(head))]
    out = ["  ".join(h.ljust(w) for h, w in zip(head, widths))]
    out.append("  ".join("-" * w for w in widths))
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in cells]
    return "\n".join(line.rstrip() for line in out)  # (docs31 D14: no padding after the last column)
