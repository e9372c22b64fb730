"""The reference VM (paper §2.4.1): purely symbolic, dict-backed connections.

It follows the same gated semantics as the NVM (see :mod:`neurovm.asm.program` for the
timing), with every connection a Python dict, so its traces are the gold standard the NVM
must reproduce tick for tick. Standard library only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from neurovm.asm.program import Instruction, Program
from neurovm.errors import NeurovmError, counted, show
from neurovm.machine import Value
from neurovm.trace import (
    DEFAULT_MAX_TICKS,
    InputSource,
    InputStream,
    RunResult,
    Trace,
    check_input,
    checked_bool,
    checked_count,
    checked_outputs,
    initial_state,
)

EMPTY = Instruction(note="empty")

__all__ = ["DEFAULT_MAX_TICKS", "RVM", "RunResult", "run_rvm"]  # RunResult re-exported


class RVM:
    """Run ``program`` symbolically. ``memories`` overrides/extends initial associations."""

    def __init__(self, program: Program, memories: dict[str, dict[str, Value]] | None = None,
                 start: str | None = None, inputs: InputSource | None = None):
        """``start``: which named program runs (None: the default); ``inputs``: what the
        environment writes when the program executes ``in REG``."""
        if not isinstance(program, Program):  # (fuzz16 B1: AttributeError deep inside)
            raise TypeError(f"program must be an assembled Program, got {type(program).__name__}")
        if memories is not None and not isinstance(memories, dict):
            raise TypeError(f"memories must be a dict, got {type(memories).__name__}")
        self.program = program
        self.conns = {c.name: c for c in program.connections}
        self.mem: dict[str, dict[str, Value]] = {k: dict(v) for k, v in program.memories.items()}
        for k, v in (memories or {}).items():
            pairs = check_memories(program, k, v)  # (before self.mem[k]: 5 was a KeyError)
            self.mem[k].update(pairs)
        self.state = initial_state(program, start)
        self.gates: Instruction = program.boot
        self.tick_count = 0
        self.inputs = InputStream(inputs)
        # the connections an ``in`` opens: most programs have none, and the tick loop is hot
        self.input_conns = frozenset(c for c, conn in self.conns.items() if conn.kind == "input")
        # which frame each stack depth holds: the last of `ret` (a call or rin) and
        # `stash_R` (push R) stored there (V30-A1: a stale slot of an older frame at the
        # same depth was read back as if it were the top one, where a fault is promised)
        self.frames: dict[Value, str] = {}
        self.frame_conns = frozenset(c for c in self.conns if _is_frame(c))  # once, not per tick
        self.ran: str | None = None  # how its run ended, once it has run

    def read_inputs(self, g: Instruction) -> str | None:
        """The environment writes the input layer for every open ``in`` gate."""
        for c in g.recalls:
            conn = self.conns[c]
            if conn.kind == "input":
                sym = self.inputs.next(self.tick_count, conn.dst)
                if sym is None:
                    return f"tick {self.tick_count}: no input left for {conn.dst!r}"
                check_input(self.program, conn.dst, sym)
                self.state[conn.src] = sym
        return None

    def step(self) -> str | None:
        """Advance one tick. Returns None, or a fault message."""
        g = self.gates
        st = self.state
        ipt = st["ipt"]
        a = int(ipt)  # type: ignore[arg-type]
        code = self.program.code
        nxt = code[a] if a < len(code) else EMPTY
        held = None  # what the input layers held before this tick's `in` wrote them
        if self.input_conns and not self.input_conns.isdisjoint(g.recalls):
            held = {self.conns[c].src: st[self.conns[c].src] for c in self.input_conns}
            fault = self.read_inputs(g)
            if fault is not None:
                return fault
        new: dict[str, Value] = {}
        for c in g.recalls:
            conn = self.conns[c]
            key = st[conn.src]
            older = self.frames.get(key, c) if c in self.frame_conns and key in self.mem[c] else c
            if older != c:
                fault = (f"tick {self.tick_count}: recall of key {key!r} in {c} from an older"
                         f" frame{_stale(c, key, older)}")
                return _undo(st, held, fault)
            try:
                new[conn.dst] = self.mem[c][key]  # type: ignore[index]
            except KeyError:
                why = _why(c, key) or _why_unbound(conn, key)
                fault = f"tick {self.tick_count}: recall of unbound key {key!r} in {c}{why}"
                return _undo(st, held, fault)
        for c in g.stores:
            conn = self.conns[c]
            self.mem[c][st[conn.src]] = st[conn.dst]  # type: ignore[index]
            if c in self.frame_conns:
                self.frames[st[conn.src]] = c
        st.update(new)
        self.gates = nxt
        self.tick_count += 1
        return None

    def run(
        self,
        max_ticks: int = DEFAULT_MAX_TICKS,
        trace: bool = True,
        outputs: tuple[str, ...] = (),
        on_tick: Callable[[int, dict[str, Value]], None] | None = None,
    ) -> RunResult:
        if self.ran is not None:  # (B30-A8: its state, memories and input went on from there)
            raise ValueError(f"this RVM already ran ({self.ran}): an RVM runs once; make a new"
                             " RVM(program, ...) (or call run_rvm) to run the program again")
        max_ticks = checked_count(max_ticks, "max_ticks")
        trace = checked_bool(trace, "trace")  # (fuzz28 F1: "no" or NaN recorded a trace)
        outputs = checked_outputs(self.program, outputs)
        if on_tick is not None and not callable(on_tick):  # (trace32 X9: a TypeError mid-run)
            raise TypeError(f"on_tick must be a function (tick, state) -> None, got {show(on_tick)}")
        # (trace32 X9: a run stopped by an error, an input symbol no `in` can hold or one
        # on_tick raised, could be run on from where it stopped, its trace starting there)
        self.ran = "stopped by an error"
        t0 = time.perf_counter()
        regs = tuple(r.name for r in self.program.registers)
        tr = Trace(regs) if trace else None
        outs: dict[str, list[tuple[int, Value]]] = {r: [] for r in outputs}
        writers = {r: {c.name for c in self.program.connections if c.dst == r} for r in outputs}
        outcome, message = "limit", f"no halt within {counted(max_ticks, 'tick')}"
        while True:
            g = self.gates
            if tr is not None:
                tr.rows.append((tuple(self.state[r] for r in regs), g.gate_names))
            if g.halt:
                outcome, message = "halt", ""
                break
            if not g.recalls and not g.stores:
                outcome, message = "fault", f"tick {self.tick_count}: no gate open (ipt={self.state['ipt']})"
                break
            if self.tick_count >= max_ticks:
                break
            t = self.tick_count
            fault = self.step()
            if fault is not None:
                outcome, message = "fault", fault
                break
            for r in outputs:
                if writers[r].intersection(g.recalls):
                    outs[r].append((t, self.state[r]))
            if on_tick is not None:
                on_tick(t, self.state)
        self.ran = f"{outcome} at tick {self.tick_count}"
        if tr is not None:
            tr.outcome, tr.message = outcome, message
        plastic = {c.name: dict(self.mem[c.name]) for c in self.program.learned_connections}
        return RunResult(
            ticks=self.tick_count,
            outcome=outcome,
            message=message,
            final=dict(self.state),
            memories=plastic,
            trace=tr,
            outputs=outs,
            seconds=time.perf_counter() - t0,
        )


def _undo(state: dict[str, Value], held: dict[str, Value] | None, fault: str) -> str:
    """A tick that faults changes nothing: put back what its `in` wrote into the input
    layer, so the final registers are the trace's last row, as the NVM reports them
    (trace32 X3: `in a | recall t` with t unbound left the symbol read in `__in`)."""
    if held:
        state.update(held)
    return fault


def _is_frame(connection: str) -> bool:
    return connection == "ret" or connection.startswith("stash_")


def _stale(connection: str, key: Value, top: str) -> str:
    """Why a stack slot that holds a value of an older frame faults: the frame on top of
    the stack at ``key`` was stored by ``top`` (``ret``: a call or rin; ``stash_R``: push R)."""
    left = "a call or rin" if top == "ret" else f"push {top[len('stash_'):]}"
    if connection == "ret":
        return (f" (no return address at stack depth {key}: the frame on top was left by"
                f" {left}, not a call or rin)")
    reg = connection[len("stash_"):]
    return (f" (pop {reg}: the frame on top at stack depth {key} was left by {left}, not"
            f" push {reg}; each register has its own slots, so push a then pop b faults)")


def _why_unbound(conn, key: Value) -> str:
    """What an unbound key of a mov, a jump through a register or a user's table means
    (V30-A2: these faults named the connection alone)."""
    if conn.kind == "mov":
        return f" ({conn.dst!r} cannot hold {key!r}: it is not one of its symbols)"
    if conn.name.startswith("jump_"):
        return (f" ({conn.src!r} holds {key!r}, which is no label: `jmp {conn.src}` and"
                f" `call {conn.src}` need one)")
    if conn.kind == "user":
        return f" (no association of {conn.name!r} binds {key!r}, and it has no default)"
    return ""


def _why(connection: str, key: str = "") -> str:
    """What an unbound key of the machine's own connections (stack, heap) means."""
    if connection == "push":
        return " (stack overflow: calls, rin and pushes nest deeper than the .stack depth)"
    if connection == "pop":
        return " (stack underflow: a pop or return with nothing on the stack)"
    if connection.startswith("stash_"):
        reg = connection[len("stash_"):]
        return (f" (pop {reg}: no {reg} was pushed at stack depth {key}; each register has its"
                " own slots, so push a then pop b faults)")
    if connection == "ret":
        return (f" (no return address at stack depth {key}: the frame on top was left by a push,"
                " not a call or rin)")
    if connection == "mov___hf_hp" and key == "full":
        return " (heap full: alloc past the last .heap cell)"
    if connection in ("__hnx", "__hpv"):
        # (old35 O3: "off either end" where hp had never been set: the 2019 NVM's memory
        # frame starts at 0, and a re-expression of its tests walked from hp's nil)
        return (f" ({'nxt' if connection == '__hnx' else 'prv'} from {key}: hp holds nil until"
                " an alloc, a put of hp or a preset sets it, and again past either end of the"
                " heap)")
    if connection == "__ref":
        return f" (drf {key}: no ref stored the heap address of {key!r})"
    return ""


def run_rvm(program: Program, memories=None, start: str | None = None,
            inputs: InputSource | None = None, **kw) -> RunResult:
    return RVM(program, memories, start, inputs).run(**kw)


def check_memories(program: Program, connection: str, pairs: dict[str, Value]) -> dict:
    """``memories=`` overrides must name a connection and fit its registers (user error);
    the pairs as the machine holds them (a real vector a tuple of floats). trace32 X8: a
    vector of strings, bools or NaN was taken (the trace then held ('a', 'b', 'c') in a
    real register), and a list of pairs was an AttributeError."""
    import numbers

    try:
        c = program.connection(connection)
    except (ValueError, TypeError):
        raise NeurovmError(f"memories: unknown connection {show(connection)}") from None
    if not isinstance(pairs, dict):
        raise TypeError(f"memories[{connection!r}] must be a dict of key -> value, got "
                        f"{show(pairs)}")
    src, dst = program.register(c.src), program.register(c.dst)
    keys, vals = set(src.symbols or ()), set(dst.symbols or ())
    out: dict[str, Value] = {}
    for k, v in pairs.items():
        if k not in keys:
            raise NeurovmError(f"memories: key {k!r} of {connection!r} is not a symbol of {c.src!r}")
        if dst.real:
            if not (isinstance(v, tuple) and len(v) == dst.size and all(
                    isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
                    for x in v)):
                raise NeurovmError(f"memories: value of {connection!r}[{k!r}] must be a tuple "
                                   f"of {dst.size} finite numbers, got {show(v)}")
            out[k] = tuple(float(x) for x in v)
        elif not isinstance(v, str) or v not in vals:
            raise NeurovmError(f"memories: value {show(v)} of {connection!r} is not a symbol of {c.dst!r}")
        else:
            out[k] = v
    return out
