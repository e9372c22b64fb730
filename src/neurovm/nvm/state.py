"""What changes while a batch of NVM instances runs, and the per-tick views of the gate bits
that the steps of :mod:`neurovm.nvm.tick` share (open instances per gate, scratch buffers)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch


@dataclass
class RunState:
    """Everything that changes while a batch runs."""

    W: dict[str, torch.Tensor]  # connection -> [N, M] shared or [B, N, M] per instance
    acts: dict[str, torch.Tensor]  # register -> [B, N]
    gb: torch.Tensor  # gate bits acting this tick [B, G]
    halted: torch.Tensor  # [B] bool
    ticks: list[int]
    outcome: list[str]
    batch: int = 1  # B, the number of instances
    t: int = 0
    any_halted: bool = False
    gf: torch.Tensor | None = None  # gb as floats, made when a tick needs it
    extra: dict = field(default_factory=dict)
    gn: np.ndarray | None = None  # gb as a NumPy array (the tick's bookkeeping reads it)
    grad: bool = False  # gradients recorded: no in-place updates, no reused buffers
    opened: dict = field(default_factory=dict)  # gate -> instances it opens, this tick
    count: np.ndarray | None = None  # per gate: in how many instances it is open, this tick
    on_cpu: bool = True
    transposed: dict = field(default_factory=dict)  # connection -> W^T (see :meth:`wt`)
    inv_tanh1: torch.Tensor | None = None  # 1/tanh(1), 0-dim, the run's dtype (tick._act)

    def set_gates(self, bits: np.ndarray) -> None:
        """The next tick's gate bits ``[B, G]`` (bool)."""
        t = torch.from_numpy(bits)
        self.gb = t if self.on_cpu else t.to(self.gb.device)
        self.gn = bits

    def new_tick(self) -> None:
        """Read this tick's gate bits: NumPy view, open counts, no cached views."""
        if self.gn is None:
            self.on_cpu = self.gb.device.type == "cpu"
            self.gn = self.gb.cpu().numpy()
        if self.batch > 1:
            self.count = np.count_nonzero(self.gn, axis=0)
        self.opened = {}
        self.gf = None

    def wt(self, name: str) -> torch.Tensor:
        """``W[name].T``, contiguous (shared ``[N, M]`` weights), since ``x @ W^T`` is
        fastest with W^T laid out in rows: made once per run, and a store adds its change to
        W and to this copy (a copy always: ``.T.contiguous()`` is a view when a side is 1)."""
        t = self.transposed.get(name)
        if t is None:
            w = self.W[name]
            t = self.transposed[name] = w.T.clone(memory_format=torch.contiguous_format)
        return t

    def _to_device(self, a: np.ndarray) -> torch.Tensor:
        t = torch.from_numpy(a)
        return t if self.on_cpu else t.to(self.gb.device)

    def open_in(self, gate: int) -> torch.Tensor:
        """The instances (a LongTensor on the batch's device) whose ``gate`` is open."""
        idx = self.opened.get(gate)
        if idx is None:
            idx = self._to_device(np.flatnonzero(self.gn[:, gate]))
            self.opened[gate] = idx
        return idx

    def buffer(self, name: str, slot: str, like: torch.Tensor, rows: int) -> torch.Tensor | None:
        """Without gradients, the first ``rows`` rows of a per-run scratch tensor shaped like
        ``like`` (``[B, N, M]``, or ``[N, M]`` for one instance; allocated once, not on every
        tick); with gradients, None."""
        if self.grad:
            return None
        buf = self.extra.get((name, slot))
        if buf is None:
            buf = self.extra[(name, slot)] = torch.empty_like(like)
        return buf[:rows]

    def rows_of(self, name: str, w: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """``w[idx]`` for per-instance weights ``w [B, N, M]`` (into a scratch buffer)."""
        buf = self.buffer(name, "rows", w, idx.shape[0])
        return w.index_select(0, idx) if buf is None else torch.index_select(w, 0, idx, out=buf)

    def none_open(self, gates: list[int]) -> torch.Tensor:
        """The instances (a LongTensor) in which no gate of ``gates`` is open."""
        return self._to_device(np.flatnonzero(~self.gn[:, gates].any(1)))

    def any_open(self, gates: list[int]) -> torch.Tensor:
        """[B, 1] bool: some gate of ``gates`` is open in the instance."""
        key = tuple(gates)
        m = self.opened.get(key)
        if m is None:
            m = self._to_device(self.gn[:, gates].any(1)).unsqueeze(1)
            self.opened[key] = m
        return m
