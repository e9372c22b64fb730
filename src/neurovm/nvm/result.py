"""The result of a batched NVM run: final activities and weights, the recorded ticks, and
their decoding into the RVM's trace format (decoding is observation only: nothing in the
network reads it back)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch

from neurovm.errors import counted, show
from neurovm.machine import Value
from neurovm.trace import (
    UNDECODABLE,
    RunResult,
    Trace,
    check_same_registers,
    checked_bool,
    checked_tolerance,
    first_divergence,
)

if TYPE_CHECKING:
    from neurovm.nvm.network import NVM
    from neurovm.nvm.record import Recording


@dataclass
class NVMRun:
    """The result of one batched run. Per-instance views come from :meth:`result`."""

    nvm: NVM
    batch: int
    ticks: list[int]
    outcome: list[str]
    acts: dict[str, torch.Tensor]  # final activities [B, N]
    weights: dict[str, torch.Tensor]  # final weights: [N, M] shared or [B, N, M]
    outputs: dict[str, list[list[tuple[int, torch.Tensor]]]]  # reg -> per instance [(t, v)]
    rows: Recording | None = None  # the recorded ticks (record=True), for traces
    seconds: float = 0.0
    message: str = ""  # a watched run's fault (one instance): its tick and register
    # instance 0's alone: ``message`` says nothing of the others (B30-A1: a batch's other
    # instances, halted ones too, reported instance 0's fault as theirs); ``dry``: per
    # instance, (tick, register) where its input first had no symbol to give, or None
    dry: list = field(default_factory=list)
    # (weights, starts, per instance the input symbols it read) of the run, to run one
    # instance again to its fault's tick (:meth:`_memories_at`)
    replay: tuple | None = None

    def weight(self, name: str, b: int) -> torch.Tensor:
        """Connection ``name``'s final weights in instance ``b`` (B30-A4: any b of a shared
        matrix, a bare KeyError for an unknown name)."""
        b = self.instance(b)
        if not isinstance(name, str) or name not in self.weights:
            raise ValueError(f"{show(name)} is not a connection of the program")
        w = self.weights[name]
        return w[b] if w.dim() == 3 else w

    def _register(self, name: object) -> str:
        """``name`` as a register of the program, else a ValueError naming it (B30-A4)."""
        if not isinstance(name, str) or name not in self.nvm.reg_names:
            raise ValueError(f"{show(name)} is not a register of the program")
        return name

    def decode_register(self, name: str, b: int) -> Value:
        return self.decode_value(self._register(name), self.acts[name][self.instance(b)])

    def decode_value(self, name: str, v: torch.Tensor) -> Value:
        """One activity ``[N]`` of register ``name`` as the RVM holds it: a symbol (``?``
        where none is within reach), or a tuple of floats for a real register."""
        v = v.detach().double().cpu().numpy()
        if name in self.nvm.real:
            return tuple(float(x) for x in v)
        sym, _ = self.nvm.compiled.codecs[name].decode(v)
        return sym if sym is not None else UNDECODABLE

    def instance(self, b: object) -> int:
        """``b`` as an instance of this batch: an int from 0 to B - 1, else a TypeError or
        IndexError naming it (fuzz18 B1: trace('0') failed inside, -1 was Python's last)."""
        import numbers

        if isinstance(b, bool) or not isinstance(b, numbers.Integral):
            raise TypeError(f"instance must be an int, got {type(b).__name__}")
        if not 0 <= int(b) < len(self.ticks):
            raise IndexError(f"instance {b} of a batch of {len(self.ticks)}")
        return int(b)

    def trace(self, b: int = 0) -> Trace:
        """Decode instance ``b``'s recorded activity into the RVM's trace format."""
        b = self.instance(b)
        if self.rows is None:
            raise ValueError("run with record=True to get traces")
        return decode_rows(self.nvm, self.rows, b, self.ticks[b], self.outcome[b])

    def code_matrix(self, name: str) -> torch.Tensor:
        """Recorded symbol indices of register ``name``: ``[T, B]`` (-1 undecodable), or the
        recorded values ``[T, B, N]`` for a real register."""
        if self.rows is None:
            raise ValueError("run with record=True")
        return self.rows.codes(self._register(name))

    def first_divergence(self, b: int, expected: Trace, atol: float = 1e-4) -> dict | None:
        """Like :func:`neurovm.trace.first_divergence` against instance ``b``, vectorized.

        Much faster than decoding a full trace when checking many instances of a batch.
        """
        c = self.nvm.compiled
        b = self.instance(b)  # (B30-A4: 2 of 2 was "list index out of range", -1 the last)
        if not isinstance(expected, Trace):
            raise TypeError(f"expected must be a Trace (run_rvm(...).trace), got {show(expected)}")
        checked_tolerance(atol)
        check_same_registers(expected.registers, self.nvm.reg_names)
        if expected.ticks != self.ticks[b] or expected.outcome != self.outcome[b]:
            return first_divergence(expected, self.trace(b), atol)
        T = expected.ticks + 1
        for j, name in enumerate(expected.registers):
            col = [row[0][j] for row in expected.rows]
            got = self.code_matrix(name)[:T, b]
            if name in self.nvm.real:
                want = torch.tensor(col, dtype=got.dtype)
                if want.shape != got.shape:  # (vectors of another length: they part)
                    return first_divergence(expected, self.trace(b), atol)
                # within atol, else the full comparison decides (trace32 X2: `> atol` is
                # False for a NaN, and a NaN joint angle was no divergence here)
                bad = ~((want - got).abs() <= atol).all(1)
            else:
                index = c.codecs[name].index
                want = torch.tensor([index.get(v, -2) for v in col])  # type: ignore[arg-type]
                bad = want != got
            if bool(bad.any()):
                return first_divergence(expected, self.trace(b), atol)
        gates = self.rows.gates
        gi = c.gate_index
        want_g = torch.zeros(T, len(gi), dtype=torch.bool)
        for t, row in enumerate(expected.rows):
            for g in row[1]:
                if g not in gi:  # a gate this network lacks: they part there (B30-A6)
                    return first_divergence(expected, self.trace(b), atol)
                want_g[t, gi[g]] = True
        if not torch.equal(want_g, gates[:T, b]):
            return first_divergence(expected, self.trace(b), atol)
        return None

    def _dry_fault(self, b: int, ticks: int) -> str:
        """Instance ``b``'s fault as the RVM names it where its input ran dry by ``ticks``
        (as a run of that instance alone says it), else ""."""
        dry = self.dry[b] if b < len(self.dry) else None
        if dry is None or dry[0] > ticks:
            return ""
        return f"tick {dry[0]}: no input left for {dry[1]!r}"

    def _memories_at(self, b: int, ticks: int) -> dict:
        """Instance ``b``'s plastic memories after ``ticks`` ticks: the instance alone, run
        again (deterministic, unrecorded) to there, as ``run_program`` does for a fault."""
        if self.replay is None:
            return {}
        weights, starts, read = self.replay
        one = {k: (w[b:b + 1] if w.dim() == 3 else w).detach() for k, w in (weights or {}).items()}
        start = starts if starts is None or isinstance(starts, str) else starts[b]
        with torch.no_grad():
            again = self.nvm.run(1, weights=one, max_ticks=ticks, starts=start,
                                 inputs=[read[b]])
        return again.result(0).memories

    def result(self, b: int = 0, plastic_memories: bool = True) -> RunResult:
        b = self.instance(b)
        checked_bool(plastic_memories, "plastic_memories")
        prog = self.nvm.compiled.program
        final = {r.name: self.decode_register(r.name, b) for r in prog.registers}
        mems = {}
        if plastic_memories:
            for c in prog.learned_connections:
                mems[c.name] = self.nvm.compiled.decode_memory(c.name, self.weight(c.name, b).cpu())
        tr = self.trace(b) if self.rows is not None else None
        if tr is not None and tr.outcome == "fault" and tr.rows:
            # the registers at the fault, as the RVM reports them, not whatever the network
            # went on to hold after it
            final = dict(zip(tr.registers, tr.rows[-1][0]))
            if plastic_memories and self.ticks[b] > tr.ticks:  # and so its memories (B30-A5)
                mems = self._memories_at(b, tr.ticks)
        # symbols for a symbolic register, as the RVM's outputs (B30-A3: its raw pattern)
        end = tr.ticks if tr is not None and tr.outcome == "fault" else self.ticks[b]
        outs = {r: [(t, self.decode_value(r, v)) for t, v in per[b] if t < end]
                for r, per in self.outputs.items()}
        outcome = tr.outcome if tr is not None else self.outcome[b]
        ticks = tr.ticks if tr is not None else self.ticks[b]
        # a watched run's fault names the bad write; the recording ends before it shows
        own = self.message if b == 0 else self._dry_fault(b, ticks) \
            if self.outcome[b] == "fault" else ""
        message = own if tr is not None and tr.outcome == "fault" and own \
            else tr.message if tr else own
        if tr is None and outcome == "limit":
            message = f"no halt within {counted(ticks, 'tick')}"  # as the RVM and a recorded run say
        bad = [n for n, v in final.items() if v == UNDECODABLE]
        if tr is None and outcome == "fault" and not message:  # every gate closed (valid17 B2)
            message = (f"tick {ticks}: no gate open" if not bad else
                       f"no gate open at tick {ticks}, register {bad[0]!r} undecodable; a "
                       "recorded run (--trace) finds the tick of the fault")
        if tr is None and bad and outcome in ("halt", "limit"):
            # without a recording the fault's tick is unknown, but not that it happened (a
            # run that ran into the tick limit with a register off every symbol left the
            # symbolic regime somewhere on the way: the RVM reports that run as a fault too)
            outcome = "fault"
            message = (f"register {bad[0]!r} undecodable at the end"
                       + (" and no halt" if self.outcome[b] == "limit" else "")
                       + "; a recorded run (--trace) finds the tick of the fault")
        if tr is not None and tr.outcome == "fault" and (dry := self._dry_fault(b, ticks)):
            # its input ran dry: the cause, as the RVM names it (B30-A2: a recorded run
            # said "register 'r0' undecodable", one tick after the `in` that read nothing)
            message = tr.message = dry
        return RunResult(ticks, outcome, message, final, mems, tr, outs, self.seconds)


def decode_rows(nvm: NVM, rows: Recording, b: int, ticks: int, outcome: str) -> Trace:
    """Instance ``b``'s recorded ticks (symbol indices per register, gate bits) as a trace;
    the first undecodable register ends it as a fault, one tick after its cause."""
    prog = nvm.compiled.program
    names = nvm.reg_names
    T = min(len(rows), ticks + 1)
    cols: list[list[Value]] = []
    first_bad = T
    for n in names:
        stack = rows.codes(n)[:T, b]
        if n in nvm.real:
            cols.append([tuple(row) for row in stack.double().tolist()])
            continue
        syms = nvm.compiled.codecs[n].symbols
        col: list[Value] = []
        for t, i in enumerate(stack.tolist()):
            if i >= 0:
                col.append(syms[i])
            else:
                col.append(UNDECODABLE)
                first_bad = min(first_bad, t)
        cols.append(col)
    gate_names = prog.gates
    gbits = rows.gates[:T, b].numpy()
    open_gates: dict[bytes, tuple[str, ...]] = {}  # a program has few distinct gate rows
    tr = Trace(names)
    for t in range(T):
        key = gbits[t].tobytes()
        g = open_gates.get(key)
        if g is None:
            g = open_gates[key] = tuple(sorted(gate_names[i] for i in np.flatnonzero(gbits[t])))
        tr.rows.append((tuple(col[t] for col in cols), g))
    tr.outcome = outcome
    if first_bad < T:
        # the tick before the undecodable pattern appeared is where the fault happened (even
        # if later recalls bring the pattern back: the RVM's unbound key has no later)
        reg = next(n for n, col in zip(names, cols) if col[first_bad] == UNDECODABLE)
        tr.rows = tr.rows[:first_bad]
        tr.outcome = "fault"
        tr.message = f"tick {first_bad - 1}: register {reg!r} undecodable"
    elif outcome == "fault":
        tr.message = f"tick {ticks}: no gate open"
    elif outcome == "limit":
        tr.message = f"no halt within {counted(ticks, 'tick')}"
    return tr
