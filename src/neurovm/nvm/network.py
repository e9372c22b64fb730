"""The neural VM: batched recurrent dynamics of paper eqs. 1-9 in PyTorch.

One tick, for B independent instances at once::

    gts(t+1)  = step(W_exe ipt(t))                                  # eq. 9, step at 1/2
    v_r(t+1)  = sigma(sum_C u_C(t) W_C v_src(C)(t))  if some u_C(t) = 1 for C into r  (eq. 6)
              = v_r(t)                               otherwise (the layer holds its pattern)
    W_C(t+1)  = W_C(t) + l_C(t) (v_dst - W_C v_src) v_src^T / N    # eq. 4, eq. 7

(eq. 1 is one gated recall; eq. 2 and eq. 3 one gated store.) Gates are the gts neurons' values
(eq. 8: [..., u_C, ..., l_C, ...] = v_gts) computed by the network; only the arithmetic of
connections whose gate is 0 in every instance is skipped (it would be multiplied by 0).
Decoding never feeds back: it is used for traces and results only. The halting check reads
the ``halt`` gate neuron.

Gradients flow from any layer at any tick to the initial weights of any connection passed in
``weights`` with ``requires_grad`` (the gate layer is a step function, so it is detached).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from neurovm.machine import Value
from neurovm.nvm.compile import CompiledNVM
from neurovm.nvm.learning import TANH1
from neurovm.rvm import DEFAULT_MAX_TICKS, RunResult
from neurovm.trace import UNDECODABLE, Trace, first_divergence, initial_state

_INV_TANH1 = 1.0 / TANH1


@dataclass
class _Plan:
    """What one distinct gate configuration asks of a tick (cached by gate bits)."""

    recalls: list  # (dst, is_real, [(conn, src, gate, full)], mask_gates | None)
    stores: list  # (conn, src, dst, gate, full)
    halt: bool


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
    rows: list | None = None  # recorded (acts, gate bits) per tick, for traces
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    def weight(self, name: str, b: int) -> torch.Tensor:
        w = self.weights[name]
        return w[b] if w.dim() == 3 else w

    def decode_register(self, name: str, b: int) -> Value:
        c = self.nvm.compiled
        v = self.acts[name][b].detach().double().cpu().numpy()
        if self.nvm.compiled.program.register(name).real:
            return tuple(float(x) for x in v)
        sym, _ = c.codecs[name].decode(v)
        return sym if sym is not None else UNDECODABLE

    def trace(self, b: int = 0) -> Trace:
        """Decode instance ``b``'s recorded activity into the RVM's trace format."""
        if self.rows is None:
            raise ValueError("run with record=True to get traces")
        return self.nvm.decode_rows(self.rows, b, self.ticks[b], self.outcome[b])

    def code_matrix(self, name: str) -> torch.Tensor:
        """Recorded symbol indices of register ``name``: ``[T, B]`` (-1 undecodable), or the
        recorded values ``[T, B, N]`` for a real register."""
        if self.rows is None:
            raise ValueError("run with record=True")
        cache = self.extra.setdefault("codes", {})
        if name not in cache:
            cache[name] = torch.stack([r[0][name] for r in self.rows]).cpu()
        return cache[name]

    def first_divergence(self, b: int, expected: Trace, atol: float = 1e-4) -> dict | None:
        """Like :func:`neurovm.trace.first_divergence` against instance ``b``, vectorized.

        Much faster than decoding a full trace when checking many instances of a batch.
        """
        c = self.nvm.compiled
        if expected.ticks != self.ticks[b] or expected.outcome != self.outcome[b]:
            return first_divergence(expected, self.trace(b), atol)
        T = expected.ticks + 1
        for j, name in enumerate(expected.registers):
            col = [row[0][j] for row in expected.rows]
            got = self.code_matrix(name)[:T, b]
            if name in self.nvm.real:
                want = torch.tensor(col, dtype=got.dtype)
                bad = ((want - got).abs() > atol).any(1)
            else:
                index = c.codecs[name].index
                want = torch.tensor([index.get(v, -2) for v in col])  # type: ignore[arg-type]
                bad = want != got
            if bool(bad.any()):
                return first_divergence(expected, self.trace(b), atol)
        gates = self.extra.get("gates")
        if gates is None:
            gates = self.extra["gates"] = torch.stack([r[1] for r in self.rows]).cpu()
        gi = c.gate_index
        want_g = torch.zeros(T, len(gi), dtype=torch.bool)
        for t, row in enumerate(expected.rows):
            for g in row[1]:
                want_g[t, gi[g]] = True
        if not torch.equal(want_g, gates[:T, b]):
            return first_divergence(expected, self.trace(b), atol)
        return None

    def result(self, b: int = 0, plastic_memories: bool = True) -> RunResult:
        prog = self.nvm.compiled.program
        final = {r.name: self.decode_register(r.name, b) for r in prog.registers}
        mems = {}
        if plastic_memories:
            for c in prog.connections:
                if c.plastic and c.kind == "user":
                    mems[c.name] = self.nvm.compiled.decode_memory(c.name, self.weight(c.name, b).cpu())
        tr = self.trace(b) if self.rows is not None else None
        outs = {
            r: [(t, tuple(float(x) for x in v.detach().cpu().double())) for t, v in per[b]]
            for r, per in self.outputs.items()
        }
        outcome = tr.outcome if tr is not None else self.outcome[b]
        ticks = tr.ticks if tr is not None else self.ticks[b]
        message = tr.message if tr else ""
        bad = [n for n, v in final.items() if v == UNDECODABLE]
        if tr is None and bad and outcome == "halt":
            # without a recording the fault's tick is unknown, but not that it happened
            outcome, message = "fault", f"register {bad[0]!r} undecodable at the end"
        return RunResult(ticks, outcome, message, final, mems, tr, outs, self.seconds)


def _recall(w: torch.Tensor, x: torch.Tensor, idx: torch.Tensor | None = None) -> torch.Tensor:
    """W x for every instance (or the instances ``idx``): ``[B, N]`` (or ``[len(idx), N]``).

    ``w`` is ``[N, M]`` shared by all instances or ``[B, N, M]`` one per instance.
    """
    if idx is not None:
        x = x[idx]
        if w.dim() == 3:
            w = w[idx]
    if w.dim() == 2:
        return x @ w.T
    return torch.bmm(w, x.unsqueeze(2)).squeeze(2)


class NVM:
    """A compiled NVM as tensors of one dtype on one device, ready to run batches."""

    def __init__(self, compiled: CompiledNVM, dtype: torch.dtype = torch.float32,
                 device: str | torch.device = "cpu", threads: int | None = 1):
        """``threads``: torch CPU threads while a batch runs (restored afterwards). The
        layers are small, so one thread is fastest and never fights other processes; None
        leaves torch's setting alone."""
        self.compiled = compiled
        self.threads = threads
        self.dtype = dtype
        self.device = torch.device(device)
        prog = compiled.program
        self.conns = prog.connections
        self.C = len(self.conns)
        self.halt_gate = compiled.gate_index["halt"]
        self.real = {r.name for r in prog.registers if r.real}
        self.weights = {k: w.to(dtype=dtype, device=self.device) for k, w in compiled.weights.items()}
        self.exe_t = compiled.exe.T.contiguous().to(dtype=dtype, device=self.device)  # [N_ipt, G]
        state = initial_state(prog)
        self.init_acts = {
            r.name: compiled.encode_value(r.name, state[r.name]).to(dtype=dtype, device=self.device)
            for r in prog.registers
        }
        boot = torch.zeros(compiled.num_gates, dtype=torch.bool)
        boot[compiled.gate_index["inc"]] = True
        self.boot = boot.to(self.device)
        self.reg_names = tuple(r.name for r in prog.registers)
        self._plans: dict[bytes, _Plan] = {}
        self._patterns = {
            n: torch.from_numpy(cd.patterns).to(dtype=dtype, device=self.device)
            for n, cd in compiled.codecs.items()
        }

    # ------------------------------------------------------------------ plans
    def _plan(self, anyf: np.ndarray, allf: np.ndarray) -> _Plan:
        key = anyf.tobytes() + allf.tobytes()
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        by_dst: dict[str, list] = {}
        stores = []
        for i, c in enumerate(self.conns):
            if anyf[i]:
                by_dst.setdefault(c.dst, []).append((c.name, c.src, i, bool(allf[i])))
            j = self.C + i
            if anyf[j]:
                stores.append((c.name, c.src, c.dst, j, bool(allf[j])))
        recalls = []
        for dst, terms in by_dst.items():
            every = any(full for *_, full in terms)
            mask = None if every else torch.tensor([g for _, _, g, _ in terms], device=self.device)
            recalls.append((dst, dst in self.real, terms, mask))
        plan = _Plan(recalls, stores, bool(anyf[self.halt_gate]))
        self._plans[key] = plan
        return plan

    # ------------------------------------------------------------------ run
    def run(self, *args, **kwargs) -> NVMRun:
        """Run ``batch`` instances until every one halts (see :meth:`_run` for arguments)."""
        if self.threads is None or self.device.type != "cpu":
            return self._run(*args, **kwargs)
        before = torch.get_num_threads()
        torch.set_num_threads(self.threads)
        try:
            return self._run(*args, **kwargs)
        finally:
            torch.set_num_threads(before)

    def _run(
        self,
        batch: int = 1,
        weights: dict[str, torch.Tensor] | None = None,
        max_ticks: int = DEFAULT_MAX_TICKS,
        record: bool = False,
        outputs: tuple[str, ...] = (),
    ) -> NVMRun:
        """Run ``batch`` instances until every one halts (or faults, or ``max_ticks``).

        ``weights`` overrides initial weights: ``[N, M]`` shared by all instances (e.g.
        trainable parameters) or ``[B, N, M]`` per instance (e.g. a problem's ``obj_at``).
        """
        t0 = time.perf_counter()
        B = batch
        grad = torch.is_grad_enabled()
        W: dict[str, torch.Tensor] = dict(self.weights)
        for k, w in (weights or {}).items():
            if k not in W:
                raise KeyError(f"unknown connection {k!r}")
            W[k] = w.to(dtype=self.dtype, device=self.device)
        if B == 1:
            W = {k: (w[0] if w.dim() == 3 else w) for k, w in W.items()}
        plastic = {c.name for c in self.conns if c.plastic}
        for k in plastic:  # private copies: stores must not touch the caller's tensors
            w = W[k]
            W[k] = (w.expand(B, *w.shape).clone() if (B > 1 and w.dim() == 2) else w.clone())
        acts = {n: v.expand(B, -1).clone() for n, v in self.init_acts.items()}
        gb = self.boot.expand(B, -1).clone()  # gate bits [B, G]
        halted = torch.zeros(B, dtype=torch.bool, device=self.device)
        ticks = [-1] * B
        outcome = ["limit"] * B
        outs: dict[str, list] = {r: [[] for _ in range(B)] for r in outputs}
        rows: list | None = [] if record else None
        # with record, every register is decoded as it is written (symbol index, -1 when no
        # symbol is within reach); decoding is observation only, nothing reads it back
        codes = {n: self._decode_codes(n, v) for n, v in acts.items()} if record else {}
        exe_t = self.exe_t
        any_halted = False
        t = 0
        while True:
            if rows is not None:
                rows.append((dict(codes), gb))
            if B == 1:
                bits = gb[0].cpu().numpy()
                anyf = allf = bits
            else:
                anyf = gb.any(0).cpu().numpy()
                allf = gb.all(0).cpu().numpy()
            plan = self._plan(anyf, allf)
            stop = False
            if B == 1:
                if plan.halt or not anyf.any():
                    ticks[0], outcome[0] = t, ("halt" if plan.halt else "fault")
                    stop = True
            else:
                live = gb.any(1)
                done = (gb[:, self.halt_gate] | ~live) & ~halted
                if plan.halt or not bool(live.all()):
                    for b in done.nonzero().flatten().tolist():
                        ticks[b] = t
                        outcome[b] = "halt" if bool(gb[b, self.halt_gate]) else "fault"
                    halted = halted | done
                    any_halted = True
                    stop = bool(halted.all())
            if stop or t >= max_ticks:
                break
            gnext = (acts["ipt"] @ exe_t) > 0.5  # eq. 9: [B, G]
            if any_halted:
                gnext = torch.where(halted.unsqueeze(1), gb, gnext)
            new = {}
            gf = None
            for dst, is_real, terms, mask in plan.recalls:
                if len(terms) == 1 and terms[0][3]:  # one connection, open in every instance
                    name, src, _, _ = terms[0]
                    acc = _recall(W[name], acts[src])
                else:
                    # instances whose gate is closed contribute 0 (eq. 6)
                    if gf is None:
                        gf = gb.to(self.dtype)
                    acc = None
                    for name, src, gi, full in terms:
                        w = W[name]
                        if full:
                            out = _recall(w, acts[src])
                        else:
                            idx = gb[:, gi].nonzero().squeeze(1)
                            if w.dim() == 2 and 4 * len(idx) > B:
                                # shared weights, open in many instances: mask, don't gather
                                out = _recall(w, acts[src]) * gf[:, gi : gi + 1]
                                acc = out if acc is None else acc + out
                                continue
                            # compute only the instances whose gate is open
                            base = acc if acc is not None else torch.zeros_like(acts[dst])
                            acc = base.index_add(0, idx, _recall(w, acts[src], idx))
                            continue
                        acc = out if acc is None else acc + out
                v = acc if is_real else torch.tanh(acc) * _INV_TANH1  # eq. 5 (identity if real)
                if mask is not None:
                    v = torch.where(gb.index_select(1, mask).any(1, keepdim=True), v, acts[dst])
                new[dst] = v
            for name, src, dst, gi, full in plan.stores:
                w = W[name]
                x, y = acts[src], acts[dst]  # [B, M], [B, N]
                scale = 1.0 / x.shape[1]
                if w.dim() == 2:  # B == 1
                    d = torch.outer(y[0] - w @ x[0], x[0]) * scale
                    W[name] = w + d if grad else w.add_(d)
                    continue
                idx = None if full else gb[:, gi].nonzero().squeeze(1)
                if idx is not None:
                    x, y = x[idx], y[idx]
                wi = w if idx is None else w[idx]
                d = (y - torch.bmm(wi, x.unsqueeze(2)).squeeze(2)).unsqueeze(2) * (x.unsqueeze(1) * scale)
                if idx is None:
                    W[name] = w + d if grad else w.add_(d)
                else:
                    W[name] = w.index_add(0, idx, d) if grad else w.index_add_(0, idx, d)
            for dst, _, _, mask in plan.recalls:
                if dst in outs:
                    v = new[dst]
                    if mask is None:
                        who = range(B)
                    else:  # only instances whose own gate into the output was open
                        who = gb.index_select(1, mask).any(1).nonzero().flatten().tolist()
                    for b in who:
                        outs[dst][b].append((t, v[b]))
            acts.update(new)
            if rows is not None:
                for n, v in new.items():
                    codes[n] = self._decode_codes(n, v)
            gb = gnext
            t += 1
        for b in range(B):
            if ticks[b] < 0:
                ticks[b] = t
        run = NVMRun(self, B, ticks, outcome, acts, W, outs, rows,
                     time.perf_counter() - t0)
        return run

    # ------------------------------------------------------------------ decoding
    def _decode_codes(self, name: str, v: torch.Tensor) -> torch.Tensor:
        """Symbol indices [B] of activities ``v`` [B, N] (-1: undecodable); real values as is."""
        v = v.detach()
        if name in self.real:
            return v
        sims = v @ self._patterns[name].T  # [B, S]
        best, idx = sims.max(1)
        return torch.where(best > 0.5 * v.shape[1], idx, torch.full_like(idx, -1))

    def decode_rows(self, rows: list, b: int, ticks: int, outcome: str) -> Trace:
        prog = self.compiled.program
        names = self.reg_names
        T = min(len(rows), ticks + 1)
        cols: list[list[Value]] = []
        first_bad = T
        for n in names:
            stack = torch.stack([rows[t][0][n][b] for t in range(T)]).cpu()
            if n in self.real:
                cols.append([tuple(float(x) for x in row) for row in stack.double()])
                continue
            syms = self.compiled.codecs[n].symbols
            col: list[Value] = []
            for t, i in enumerate(stack.tolist()):
                if i >= 0:
                    col.append(syms[i])
                else:
                    col.append(UNDECODABLE)
                    first_bad = min(first_bad, t)
            cols.append(col)
        gate_names = prog.gates
        gbits = torch.stack([rows[t][1][b] for t in range(T)]).cpu().numpy()
        tr = Trace(names)
        for t in range(T):
            g = tuple(sorted(gate_names[i] for i in np.flatnonzero(gbits[t])))
            tr.rows.append((tuple(col[t] for col in cols), g))
        tr.outcome = outcome
        if first_bad < T:
            # the tick before the undecodable pattern appeared is where the fault happened
            reg = next(n for n, col in zip(names, cols) if col[first_bad] == UNDECODABLE)
            tr.rows = tr.rows[:first_bad]
            tr.outcome = "fault"
            tr.message = f"tick {first_bad - 1}: register {reg!r} undecodable"
        elif outcome == "fault":
            tr.message = f"tick {ticks}: no gate open"
        elif outcome == "limit":
            tr.message = f"no halt within {ticks} ticks"
        return tr
