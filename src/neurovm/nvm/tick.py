"""One tick of the NVM, for B instances at once, as its four steps (paper eqs. 4–9).

1. gates: which connections the gate bits ``gts(t)`` open (:func:`plan_for`, cached by the
   bits), and the next gate bits ``gts(t+1) = step(W_exe ipt(t))`` (:func:`next_gates`);
2. recalls: ``v_r(t+1) = sigma(sum_C u_C W_C v_src(C))`` into every register some open
   gate writes; the others hold their pattern (:func:`recalls`);
3. stores: ``W_C(t+1) = W_C + l_C H(W_C, v_src, v_dst)`` (:func:`stores`);
4. halting: an instance stops at the tick its ``halt`` gate is open (or no gate is)
   (:func:`halting`).

Only the arithmetic of connections whose gate is 0 in every instance is skipped (it would
be multiplied by 0); where a gate is open in some instances only, the open ones are
computed and the others contribute 0 (eq. 6).

Cost: a tick is some tens of small torch ops, so the bookkeeping (which instances a gate
opens, the halting check) reads the gate bits in NumPy, once per tick; a register written by
few instances is computed on those rows only; and when no gradients are recorded, sums,
sigma and stores work in place and per-instance weights are gathered into buffers kept for
the run (see :class:`neurovm.nvm.state.RunState`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from neurovm.errors import NeurovmError
from neurovm.nvm.learning import batched_mv, delta
from neurovm.nvm.state import RunState


@dataclass
class Plan:
    """What one distinct gate configuration asks of a tick (cached by gate bits)."""

    recalls: list  # (dst, is_real, [(conn, src, gate, full)], mask_gates | None)
    stores: list  # (conn, src, dst, gate, full)
    halt: bool
    inputs: list = field(default_factory=list)  # (conn, dst, gate): `in` asks the environment
    live: bool = True  # some gate is open (in some instance)


def make_plan(conns, real: set[str], halt_gate: int, anyf: np.ndarray,
              allf: np.ndarray) -> Plan:
    """The recalls and stores of one gate configuration (``anyf``/``allf``: open in some /
    in every instance, one flag per gate)."""
    C = len(conns)
    by_dst: dict[str, list] = {}
    stores = []
    for i, c in enumerate(conns):
        if anyf[i]:
            by_dst.setdefault(c.dst, []).append((c.name, c.src, i, bool(allf[i])))
        j = C + i
        if anyf[j]:
            stores.append((c.name, c.src, c.dst, j, bool(allf[j])))
    recalls = []
    for dst, terms in by_dst.items():
        every = any(full for *_, full in terms)
        mask = None if every else [g for _, _, g, _ in terms]
        recalls.append((dst, dst in real, terms, mask))
    inputs = [(c.name, c.dst, i) for i, c in enumerate(conns) if anyf[i] and c.kind == "input"]
    return Plan(recalls, stores, bool(anyf[halt_gate]), inputs, bool(anyf.any()))


def read_inputs(s: RunState, plan: Plan, streams: list, encode) -> dict[str, torch.Tensor]:
    """Before the recalls, the environment writes the input layer of every instance whose
    ``in`` gate is open: ``encode(register, symbol)`` (zeros when the stream has run dry,
    which the recall then carries into the register: a fault, as in the RVM)."""
    if not plan.inputs:
        return {}
    layer = "__in"
    v = s.acts[layer].clone()
    for _, dst, gi in plan.inputs:
        who = [0] if s.batch == 1 else np.flatnonzero(s.gn[:, gi]).tolist()
        for b in who:
            sym = streams[b].next(s.t, dst)
            try:
                v[b] = encode(dst, sym)
            except NeurovmError as e:  # (B30-A7: which instance of a batch read it)
                if s.batch == 1:
                    raise
                raise NeurovmError(f"instance {b}, tick {s.t}: {e}") from None
    s.acts[layer] = v
    return {layer: v}


def gate_flags(s: RunState) -> tuple[np.ndarray, np.ndarray]:
    """Per gate: open in some instance, open in every instance (of the tick's gate bits)."""
    s.new_tick()
    if s.batch == 1:
        bits = s.gn[0]
        return bits, bits
    return s.count > 0, s.count == s.batch


def halting(s: RunState, plan: Plan, anyf: np.ndarray, halt_gate: int) -> bool:
    """Mark the instances that stop this tick; True when every instance has stopped."""
    if s.batch == 1:
        if plan.halt or not plan.live:
            s.ticks[0], s.outcome[0] = s.t, ("halt" if plan.halt else "fault")
            return True
        return False
    gn = s.gn
    live = gn.any(1)
    if not plan.halt and live.all():
        return False
    halted = s.halted.cpu().numpy()
    done = (gn[:, halt_gate] | ~live) & ~halted
    for b in np.flatnonzero(done).tolist():
        s.ticks[b] = s.t
        s.outcome[b] = "halt" if gn[b, halt_gate] else "fault"
    s.halted = torch.from_numpy(halted | done).to(s.gb.device)
    s.any_halted = True
    return bool(s.halted.all())


def next_gates(s: RunState, exe_t: torch.Tensor) -> np.ndarray:
    """gts(t+1) = step(W_exe ipt(t)) (eq. 9, step at 1/2) as bits ``[B, G]`` (NumPy: the
    step cuts the graph, and the tick's bookkeeping reads them there); stopped instances
    keep theirs."""
    g = torch.mm(s.acts["ipt"], exe_t)
    if s.grad:
        g = g.detach()
    gnext = (g.numpy() if s.on_cpu else g.cpu().numpy()) > 0.5
    if s.any_halted:
        gnext = np.where(s.halted.cpu().numpy()[:, None], s.gn, gnext)
    return gnext


def recall(w: torch.Tensor, x: torch.Tensor, idx: torch.Tensor | None = None,
           s: RunState | None = None, name: str = "", real: bool = True) -> torch.Tensor:
    """W x for every instance (or the instances ``idx``): ``[B, N]`` (or ``[len(idx), N]``).

    ``w`` is ``[N, M]`` shared by all instances or ``[B, N, M]`` one per instance. Given the
    run ``s``, the rows ``idx`` of per-instance weights are copied into its scratch buffer,
    and shared weights into a symbolic register (not ``real``) are read as ``s.wt(name)``
    when no gradients are recorded: faster, and rounded differently in the last bit, which
    sigma's saturation at +-1 absorbs but a real register (joint angles, into physics) or a
    gradient would carry, so those keep ``x @ w.T`` (the same numbers as ever).
    """
    if idx is not None:
        x = x.index_select(0, idx)
        if w.dim() == 3:
            w = s.rows_of(name, w, idx) if s is not None else w.index_select(0, idx)
    if w.dim() == 2:
        return x @ w.T if s is None or real or s.grad else torch.mm(x, s.wt(name))
    return batched_mv(w, x)


def _act(s: RunState, a: torch.Tensor) -> torch.Tensor:
    """sigma(a) (eq. 5); in place on the fresh sum ``a`` when no gradients are recorded,
    the factor 1/tanh(1) a 0-dim tensor of the run's dtype (the same product as the Python
    float in float32 and float64, without wrapping a scalar on every call). With gradients
    the same factor: in float16 the Python float's product rounds once, from float32, and
    the 0-dim half's twice (grad32 X3: outputs 1-3 ulps apart with and without autograd)."""
    return torch.tanh(a) * s.inv_tanh1 if s.grad else a.tanh_().mul_(s.inv_tanh1)


def _add_rows(s: RunState, acc: torch.Tensor, idx: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
    """acc with r added to its rows idx (in place on the fresh ``acc`` without gradients).
    ``idx`` never repeats a row, so each sum is one addition, as ``index_add`` makes it;
    ``index_put`` with ``accumulate`` does it 2-3x faster on these ``[B, N]`` layers."""
    if s.grad:
        return acc.index_put((idx,), r, accumulate=True)
    return acc.index_put_((idx,), r, accumulate=True)


def _summed_input(s: RunState, dst: str, real: bool, terms: list, dtype) -> torch.Tensor:
    """sum_C u_C W_C v_src(C) over the open connections into ``dst`` (eq. 6): first the
    connections computed for every instance (masked where some are closed), then the
    gathered ones added into their open instances' rows."""
    if len(terms) == 1 and terms[0][3]:  # one connection, open in every instance
        name, src, _, _ = terms[0]
        return recall(s.W[name], s.acts[src], s=s, name=name, real=real)
    acc = None
    gathered = []
    for name, src, gi, full in terms:
        w = s.W[name]
        if not full and _gathered(s, w, gi):
            gathered.append((name, src, gi))
            continue
        out = recall(w, s.acts[src], s=s, name=name, real=real)
        if not full:  # shared weights, open in many instances: mask, don't gather
            if s.gf is None:
                s.gf = s.gb.to(dtype)
            col = s.gf[:, gi : gi + 1]
            out = out * col if s.grad else out.mul_(col)
        acc = out if acc is None else (acc + out if s.grad else acc.add_(out))
    for name, src, gi in gathered:
        idx = s.open_in(gi)
        if acc is None:
            acc = torch.zeros_like(s.acts[dst])
        acc = _add_rows(s, acc, idx, recall(s.W[name], s.acts[src], idx, s, name, real))
    return acc  # type: ignore[return-value]


def _gathered(s: RunState, w: torch.Tensor, gate: int) -> bool:
    """The recall through ``gate`` is computed for its open instances only (gathered):
    always for per-instance weights; for shared ones when at most a quarter are open."""
    return w.dim() == 3 or 4 * int(s.count[gate]) <= s.batch


def _sparse_recall(s: RunState, dst: str, is_real: bool, terms: list,
                   mask: list[int]) -> torch.Tensor:
    """A register written in few instances, every recall into it gathered: the sum, sigma
    and the write touch only the instances some gate into it opens."""
    rows = np.flatnonzero(s.gn[:, mask].any(1))
    acc = None
    for name, src, gi, _ in terms:
        r = recall(s.W[name], s.acts[src], s.open_in(gi), s, name, is_real)
        if len(terms) == 1:
            acc = r
            break
        if acc is None:
            acc = torch.zeros(len(rows), r.shape[1], dtype=r.dtype, device=r.device)
        pos = s._to_device(np.searchsorted(rows, np.flatnonzero(s.gn[:, gi])))
        acc = _add_rows(s, acc, pos, r)
    v = acc if is_real else _act(s, acc)  # eq. 5 (identity for a real register)
    return s.acts[dst].index_copy(0, s._to_device(rows), v)


def recalls(s: RunState, plan: Plan, dtype) -> dict[str, torch.Tensor]:
    """New activities of every register an open recall gate writes (eqs. 5, 6); where the
    gates into a register are open in some instances only, the others hold their pattern."""
    new = {}
    for dst, is_real, terms, mask in plan.recalls:
        if mask is None and len(terms) == 1:  # one connection, open in every instance
            name, src, _, _ = terms[0]
            acc = recall(s.W[name], s.acts[src], s=s, name=name, real=is_real)
            new[dst] = acc if is_real else _act(s, acc)
            continue
        if mask is not None and all(_gathered(s, s.W[t[0]], t[2]) for t in terms):
            new[dst] = _sparse_recall(s, dst, is_real, terms, mask)
            continue
        acc = _summed_input(s, dst, is_real, terms, dtype)
        v = acc if is_real else _act(s, acc)  # eq. 5 (identity for a real register)
        if mask is not None:
            if s.grad:
                v = torch.where(s.any_open(mask), v, s.acts[dst])
            else:  # the fresh v takes the held rows back: a few rows, not a [B, N] select
                held = s.none_open(mask)
                if len(held):
                    v.index_copy_(0, held, s.acts[dst].index_select(0, held))
        new[dst] = v
    return new


def stores(s: RunState, plan: Plan, grad: bool) -> None:
    """The fast store-erase rule on every connection whose storage gate is open (eqs. 4, 7),
    in place unless gradients are being recorded."""
    for name, src, dst, gi, full in plan.stores:
        w = s.W[name]
        x, y = s.acts[src], s.acts[dst]  # [B, M], [B, N]
        if w.dim() == 2:  # B == 1
            d = delta(w, x[0], y[0], out=s.buffer(name, "delta", w, w.shape[0]))
            if grad:  # (recalls never read W^T while gradients are recorded)
                s.W[name] = w + d
            else:
                w.add_(d)
                wt = s.transposed.get(name)
                if wt is not None:  # keep W^T in step: the same sums, element for element
                    wt.add_(d.T)
            continue
        if full:
            d = delta(w, x, y, out=s.buffer(name, "delta", w, s.batch))
            s.W[name] = w + d if grad else w.add_(d)
            continue
        idx = s.open_in(gi)
        d = delta(s.rows_of(name, w, idx), x.index_select(0, idx),
                              y.index_select(0, idx), out=s.buffer(name, "delta", w, len(idx)))
        s.W[name] = w.index_add(0, idx, d) if grad else w.index_add_(0, idx, d)


def collect_outputs(s: RunState, plan: Plan, new: dict, outs: dict) -> None:
    """Append ``(t, v)`` for every output register an instance's own open gate wrote."""
    for dst, _, _, mask in plan.recalls:
        if dst not in outs:
            continue
        v = new[dst]
        if mask is None:
            who = range(s.batch)
        else:
            who = np.flatnonzero(s.gn[:, mask].any(1)).tolist()
        for b in who:
            outs[dst][b].append((s.t, v[b]))
