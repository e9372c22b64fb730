"""What a recorded NVM run (``record=True``) keeps for its traces, and how it decodes them.

Per tick the run notes its gate bits and, for every register, which of the register's writes
is the current one. The writes themselves are decoded into symbol indices in chunks: one
similarity product for :data:`CHUNK` writes of a register, instead of one per write and
tick (decoding a write as it happens cost about as much as the tick itself). A chunk's
activities are kept until it is decoded, so the memory is bounded by ``CHUNK`` writes per
register whatever the length of the run. Decoding is observation only: nothing in the
network reads it back.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from neurovm.nvm.network import NVM

#: Writes of one register decoded together.
CHUNK = 64


class Recorder:
    """Collects a run's ticks (:meth:`tick`) and register writes (:meth:`write`)."""

    def __init__(self, nvm: NVM, acts: dict[str, torch.Tensor], watch: bool = False):
        """``watch`` (one instance): note in :attr:`first_bad` the tick at which the first
        undecodable write of a symbolic register shows, once its chunk is decoded (as
        :class:`FaultWatch` does for unrecorded runs), so the run can stop there."""
        self.nvm = nvm
        self.names = tuple(acts)
        self.decoded: dict[str, list[torch.Tensor]] = {n: [] for n in self.names}
        self.pending: dict[str, list[torch.Tensor]] = {n: [] for n in self.names}
        self.shows: dict[str, list[int]] = {n: [] for n in self.names}  # watched: tick shown
        self.count = dict.fromkeys(self.names, 0)  # writes so far; the last is current
        self.ticks: list[tuple[int, ...]] = []
        self.gates: list[torch.Tensor] = []
        self.watch = watch
        self.first_bad: int | None = None
        self.bad_register: str | None = None  # the register of that write
        self.write(acts, -1)  # write 0 of every register: the start state, shown at tick 0

    def tick(self, gates: torch.Tensor) -> None:
        """The state a tick starts from: the current writes and the gate bits ``[B, G]``."""
        self.ticks.append(tuple(self.count[n] - 1 for n in self.names))
        self.gates.append(gates)

    def write(self, new: dict[str, torch.Tensor], t: int) -> None:
        """Registers written at tick ``t`` (shown at ``t + 1``), activities ``[B, N]`` (never
        changed afterwards)."""
        for n, v in new.items():
            self.count[n] += 1
            pending = self.pending[n]
            pending.append(v.detach())
            if self.watch:
                self.shows[n].append(t + 1)
            if len(pending) >= CHUNK:
                if self.watch:  # every register's writes so far, as FaultWatch decodes them
                    for m in self.names:
                        self._flush(m)
                else:
                    self._flush(n)

    def _flush(self, n: str) -> None:
        pending = self.pending[n]
        if not pending:
            return
        v = torch.stack(pending)  # [K, B, N]
        if n not in self.nvm.real:
            v = self.nvm.compiled.codecs[n].decode_batch(v, margins=False)[0]  # [K, B]
            bad = torch.nonzero(v[:, 0] < 0) if self.watch else ()
            if len(bad):
                t = self.shows[n][int(bad[0, 0])]
                if self.first_bad is None or t < self.first_bad:
                    self.first_bad, self.bad_register = t, n
        self.decoded[n].append(v)
        self.pending[n], self.shows[n] = [], []

    def finish(self) -> Recording:
        for n in self.names:
            self._flush(n)
        return Recording(
            self.names,
            {n: torch.cat(self.decoded[n]).cpu() for n in self.names},
            torch.from_numpy(np.array(self.ticks, dtype=np.int64).reshape(len(self.ticks), -1)),
            torch.stack(self.gates).cpu(),
        )


class FaultWatch:
    """What an unrecorded run of one instance checks (``NVM.run(watch=True)``): that every
    write of a symbolic register is some symbol's pattern, as a recorded run would decode it,
    in chunks of :data:`CHUNK` writes (nothing kept past a chunk). :meth:`write` returns the
    tick at which the first undecodable write shows (the tick after it was made: a recorded
    run to that tick reports the fault) once its chunk is decoded, so a run stops at most
    ``CHUNK`` ticks past a fault."""

    def __init__(self, nvm: NVM):
        codecs = nvm.compiled.codecs
        self.codecs = {n: codecs[n] for n in nvm.reg_names if n not in nvm.real}
        self.pending: dict[str, list[torch.Tensor]] = {n: [] for n in self.codecs}
        self.at: dict[str, list[int]] = {n: [] for n in self.codecs}
        self.fault: tuple[int, str] | None = None  # (tick, register) of the first bad write

    def write(self, t: int, new: dict[str, torch.Tensor]) -> int | None:
        """Writes made at tick ``t`` (shown at ``t + 1``); the first bad tick, when known."""
        full = False
        for n, v in new.items():  # v [1, N], never changed afterwards
            pending = self.pending.get(n)
            if pending is not None:
                pending.append(v)
                self.at[n].append(t)
                if len(pending) >= CHUNK:
                    full = True
        return self.finish() if full else None

    def finish(self) -> int | None:
        """Decode every pending write: the tick the first undecodable one shows, or None;
        :attr:`fault` then holds the tick it was written (the fault's) and its register."""
        first = None
        for n, pending in self.pending.items():
            if pending:
                with torch.no_grad():
                    codes = self.codecs[n].decode_batch(torch.cat(pending), margins=False)[0]
                bad = torch.nonzero(codes < 0)
                if len(bad):
                    t = self.at[n][int(bad[0, 0])]
                    if first is None or t < first[0]:
                        first = (t, n)
                self.pending[n], self.at[n] = [], []
        if first is None:
            return None
        self.fault = first
        return first[0] + 1


class Recording:
    """A recorded run: ``codes(name)`` ``[T, B]`` symbol indices per tick (-1: undecodable;
    ``[T, B, N]`` values for a real register), ``gates`` ``[T, B, G]`` the gate bits."""

    def __init__(self, names: tuple[str, ...], writes: dict[str, torch.Tensor],
                 index: torch.Tensor, gates: torch.Tensor):
        self.names = names
        self.writes = writes  # register -> its writes' codes [W, B] (values [W, B, N])
        self.index = index  # [T, R]: which write of each register is current at each tick
        self.gates = gates
        self._codes: dict[str, torch.Tensor] = {}

    def __len__(self) -> int:
        return self.index.shape[0]

    def codes(self, name: str) -> torch.Tensor:
        c = self._codes.get(name)
        if c is None:
            which = self.index[:, self.names.index(name)]
            c = self._codes[name] = self.writes[name].index_select(0, which)
        return c
