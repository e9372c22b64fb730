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
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from neurovm.nvm.learning import sigma, store_erase_delta


@dataclass
class Plan:
    """What one distinct gate configuration asks of a tick (cached by gate bits)."""

    recalls: list  # (dst, is_real, [(conn, src, gate, full)], mask_gates | None)
    stores: list  # (conn, src, dst, gate, full)
    halt: bool
    inputs: list = field(default_factory=list)  # (conn, dst, gate): `in` asks the environment


@dataclass
class RunState:
    """Everything that changes while a batch runs."""

    W: dict[str, torch.Tensor]  # connection -> [N, M] shared or [B, N, M] per instance
    acts: dict[str, torch.Tensor]  # register -> [B, N]
    gb: torch.Tensor  # gate bits acting this tick [B, G]
    halted: torch.Tensor  # [B] bool
    ticks: list[int]
    outcome: list[str]
    t: int = 0
    any_halted: bool = False
    gf: torch.Tensor | None = None  # gb as floats, made when a tick needs it
    extra: dict = field(default_factory=dict)
    gn: np.ndarray | None = None  # gb as a NumPy array (the tick's bookkeeping reads it)
    opened: dict = field(default_factory=dict)  # gate -> instances it opens, this tick

    @property
    def batch(self) -> int:
        return len(self.ticks)

    def new_tick(self) -> None:
        """Forget what the last tick's gate bits said (call when ``gb`` changes)."""
        self.gn = self.gb.cpu().numpy()
        self.opened = {}
        self.gf = None

    def open_in(self, gate: int) -> torch.Tensor:
        """The instances (a LongTensor on the batch's device) whose ``gate`` is open."""
        idx = self.opened.get(gate)
        if idx is None:
            idx = torch.from_numpy(np.flatnonzero(self.gn[:, gate])).to(self.gb.device)
            self.opened[gate] = idx
        return idx

    def any_open(self, gates: list[int]) -> torch.Tensor:
        """[B, 1] bool: some gate of ``gates`` is open in the instance."""
        key = tuple(gates)
        m = self.opened.get(key)
        if m is None:
            m = torch.from_numpy(self.gn[:, gates].any(1)).to(self.gb.device).unsqueeze(1)
            self.opened[key] = m
        return m


def make_plan(conns, real: set[str], halt_gate: int, anyf: np.ndarray, allf: np.ndarray,
              device) -> Plan:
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
    return Plan(recalls, stores, bool(anyf[halt_gate]), inputs)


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
            v[b] = encode(dst, streams[b].next(s.t, dst))
    s.acts[layer] = v
    return {layer: v}


def gate_flags(s: RunState) -> tuple[np.ndarray, np.ndarray]:
    """Per gate: open in some instance, open in every instance (of the tick's gate bits)."""
    s.new_tick()
    if s.batch == 1:
        bits = s.gn[0]
        return bits, bits
    count = np.count_nonzero(s.gn, axis=0)
    return count > 0, count == s.batch


def halting(s: RunState, plan: Plan, anyf: np.ndarray, halt_gate: int) -> bool:
    """Mark the instances that stop this tick; True when every instance has stopped."""
    if s.batch == 1:
        if plan.halt or not anyf.any():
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


def next_gates(s: RunState, exe_t: torch.Tensor) -> torch.Tensor:
    """gts(t+1) = step(W_exe ipt(t)) (eq. 9, step at 1/2); stopped instances keep theirs."""
    gnext = (s.acts["ipt"] @ exe_t) > 0.5  # [B, G]
    if s.any_halted:
        gnext = torch.where(s.halted.unsqueeze(1), s.gb, gnext)
    return gnext


def recall(w: torch.Tensor, x: torch.Tensor, idx: torch.Tensor | None = None) -> torch.Tensor:
    """W x for every instance (or the instances ``idx``): ``[B, N]`` (or ``[len(idx), N]``).

    ``w`` is ``[N, M]`` shared by all instances or ``[B, N, M]`` one per instance.
    """
    if idx is not None:
        x = x.index_select(0, idx)
        if w.dim() == 3:
            w = w.index_select(0, idx)  # a copy of whole rows: far cheaper than w[idx]
    if w.dim() == 2:
        return x @ w.T
    return torch.bmm(w, x.unsqueeze(2)).squeeze(2)


def _summed_input(s: RunState, dst: str, terms: list, dtype) -> torch.Tensor:
    """sum_C u_C W_C v_src(C) over the open connections into ``dst`` (eq. 6)."""
    if len(terms) == 1 and terms[0][3]:  # one connection, open in every instance
        name, src, _, _ = terms[0]
        return recall(s.W[name], s.acts[src])
    B = s.batch
    acc = None
    for name, src, gi, full in terms:
        w = s.W[name]
        if full:
            out = recall(w, s.acts[src])
        else:
            idx = s.open_in(gi)
            if not (w.dim() == 2 and 4 * len(idx) > B):
                # compute only the instances whose gate is open
                base = acc if acc is not None else torch.zeros_like(s.acts[dst])
                acc = base.index_add(0, idx, recall(w, s.acts[src], idx))
                continue
            # shared weights, open in many instances: mask, don't gather
            if s.gf is None:
                s.gf = s.gb.to(dtype)
            out = recall(w, s.acts[src]) * s.gf[:, gi : gi + 1]
        acc = out if acc is None else acc + out
    return acc  # type: ignore[return-value]


def recalls(s: RunState, plan: Plan, dtype) -> dict[str, torch.Tensor]:
    """New activities of every register an open recall gate writes (eqs. 5, 6); where the
    gates into a register are open in some instances only, the others hold their pattern."""
    new = {}
    for dst, is_real, terms, mask in plan.recalls:
        acc = _summed_input(s, dst, terms, dtype)
        v = acc if is_real else sigma(acc)  # eq. 5 (identity for a real register)
        if mask is not None:
            v = torch.where(s.any_open(mask), v, s.acts[dst])
        new[dst] = v
    return new


def stores(s: RunState, plan: Plan, grad: bool) -> None:
    """The fast store-erase rule on every connection whose storage gate is open (eqs. 4, 7),
    in place unless gradients are being recorded."""
    for name, src, dst, gi, full in plan.stores:
        w = s.W[name]
        x, y = s.acts[src], s.acts[dst]  # [B, M], [B, N]
        if w.dim() == 2:  # B == 1
            d = store_erase_delta(w, x[0], y[0])
            s.W[name] = w + d if grad else w.add_(d)
            continue
        if full:
            d = store_erase_delta(w, x, y)
            s.W[name] = w + d if grad else w.add_(d)
            continue
        idx = s.open_in(gi)
        d = store_erase_delta(w.index_select(0, idx), x.index_select(0, idx), y.index_select(0, idx))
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
