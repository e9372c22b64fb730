"""Program + machine + memories -> initial NVM weights W(0) (paper §2.4.2, Figure 1A).

Every association, the program's own (``inc``, ``call``, ``put``, ``rin``, ``push``, ``pop``,
``mov``) and the application's, is written into its connection's weight matrix with one step
of the fast store-erase rule, starting from zero weights; ``exe`` gets one store per program
address, with the address's gate pattern (0/1 values) as the value. Weights are compiled in
float64 and cast when a network is built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from neurovm.asm.program import Instruction, Program
from neurovm.errors import NeurovmError
from neurovm.machine import Value, check_build_bytes, next_pow2
from neurovm.nvm.codec import Codec
from neurovm.nvm.learning import fast_store_erase


@dataclass
class CompiledNVM:
    program: Program
    codecs: dict[str, Codec]  # every symbolic register (ipt and spt included)
    sizes: dict[str, int]  # layer size of every register
    weights: dict[str, torch.Tensor]  # connection -> W(0), float64 [N_dst, N_src]
    exe: torch.Tensor  # float64 [G, N_ipt]
    gate_index: dict[str, int]  # gate name -> gts neuron
    seed: int

    @property
    def num_gates(self) -> int:
        return len(self.gate_index)

    @property
    def num_weights(self) -> int:
        return int(self.exe.numel() + sum(w.numel() for w in self.weights.values()))

    def gate_vector(self, ins: Instruction) -> torch.Tensor:
        g = torch.zeros(self.num_gates, dtype=torch.float64)
        for name in ins.gate_names:
            g[self.gate_index[name]] = 1.0
        return g

    def encode_value(self, register: str, value: Value) -> torch.Tensor:
        r = self.program.register(register)
        if r.real:
            return torch.tensor(value, dtype=torch.float64)
        return torch.from_numpy(self.codecs[register].encode(value))  # type: ignore[arg-type]

    def compile_memory(self, connection: str, pairs: dict[str, Value],
                       base: torch.Tensor | None = None) -> torch.Tensor:
        """Store ``pairs`` into ``connection`` with the fast store-erase rule, one step each.

        Starts from ``base`` (default: the compiled W(0) of the connection). This is how a
        problem instance becomes weights (paper §3.2: the NVM's input is initial weights).
        """
        c = self.program.connection(connection)
        w = (self.weights[connection] if base is None else base).clone()
        src, dst = self.program.register(c.src), self.program.register(c.dst)
        for k, v in pairs.items():
            if k not in self.codecs[c.src].index:
                raise NeurovmError(f"{connection}: key {k!r} is not a symbol of {src.name!r}")
            if not dst.real and v not in self.codecs[c.dst].index:
                raise NeurovmError(f"{connection}: value {v!r} is not a symbol of {dst.name!r}")
            w = fast_store_erase(w, self.encode_value(c.src, k), self.encode_value(c.dst, v))
        return w

    def decode_memory(self, connection: str, w: torch.Tensor) -> dict[str, Value]:
        """Recall every key of ``connection`` from weights ``w`` and decode the values."""
        c = self.program.connection(connection)
        keys = self.codecs[c.src]
        out = w.detach().double() @ torch.from_numpy(keys.patterns).T  # [N_dst, S_src]
        dst = self.program.register(c.dst)
        res: dict[str, Value] = {}
        for i, k in enumerate(keys.symbols):
            col = out[:, i].numpy()
            if dst.real:
                res[k] = tuple(float(x) for x in col)
            else:
                sym, _ = self.codecs[c.dst].decode(col)
                if sym is not None:
                    res[k] = sym
        return res


def layer_sizes(program: Program) -> dict[str, int]:
    """Neurons of every register's layer: a real register's size, else its codec's."""
    return {r.name: int(r.size) if (r.real or r.size is not None) else next_pow2(len(r.symbols or ()))
            for r in program.registers}


def build_bytes(program: Program) -> tuple[int, str]:
    """Bytes a float64 build of ``program`` allocates (codec patterns, every weight matrix,
    exe, one working copy of the largest matrix), and the largest item in words."""
    sizes = layer_sizes(program)
    items = [(len(program.gates) * sizes["ipt"] * 8, f"exe {len(program.gates)} x {sizes['ipt']}")]
    items += [(8 * sizes[c.dst] * sizes[c.src], f"connection {c.name!r} {sizes[c.dst]} x {sizes[c.src]}")
              for c in program.connections]
    items += [(8 * len(r.symbols or ()) * sizes[r.name],
               f"the codec of {r.name!r} ({len(r.symbols or ())} symbols x {sizes[r.name]} neurons)")
              for r in program.registers if not r.real]
    largest = max(items)
    return sum(b for b, _ in items) + largest[0], largest[1]


def check_build(program: Program, max_build_bytes: int | None = None) -> int:
    """Raise NeurovmError (with the estimate) if building ``program`` needs more memory than
    the limit (:func:`neurovm.machine.max_build_bytes`); else return the estimate."""
    need, largest = build_bytes(program)
    check_build_bytes(need, f"{program.source_file}: building the NVM (largest: {largest})",
                      max_build_bytes)
    return need


def compile_program(program: Program, seed: int = 0,
                    memories: dict[str, dict[str, Value]] | None = None,
                    max_build_bytes: int | None = None, threads: int | None = 1) -> CompiledNVM:
    """Build codecs and W(0) for every connection of ``program`` (plus extra ``memories``).

    The memory the build needs is estimated first (:func:`check_build`). ``threads``: torch
    CPU threads while compiling (restored afterwards; None leaves torch's setting alone):
    on a busy machine torch's default pool made every store far slower.
    """
    check_build(program, max_build_bytes)
    if threads is None:
        return _compile(program, seed, memories)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        return _compile(program, seed, memories)
    finally:
        torch.set_num_threads(before)


def _compile(program: Program, seed: int,
             memories: dict[str, dict[str, Value]] | None) -> CompiledNVM:
    rng = np.random.default_rng(seed)
    codecs: dict[str, Codec] = {}
    sizes: dict[str, int] = {}
    for r in program.registers:
        if r.real:
            sizes[r.name] = int(r.size or 0)
        else:
            codecs[r.name] = Codec(r.symbols or (), r.size, rng, name=r.name)
            sizes[r.name] = codecs[r.name].size
    gate_index = {name: i for i, name in enumerate(program.gates)}
    compiled = CompiledNVM(program, codecs, sizes, {}, torch.zeros(0), gate_index, seed)
    for c in program.connections:
        zero = torch.zeros(sizes[c.dst], sizes[c.src], dtype=torch.float64)
        pairs = dict(program.memories.get(c.name, {}))
        pairs.update((memories or {}).get(c.name, {}))
        compiled.weights[c.name] = compiled.compile_memory(c.name, pairs, base=zero)
    exe = torch.zeros(len(gate_index), sizes["ipt"], dtype=torch.float64)
    ipt = codecs["ipt"]
    for a, ins in enumerate(program.code):
        exe = fast_store_erase(exe, torch.from_numpy(ipt.encode(str(a))), compiled.gate_vector(ins))
    compiled.exe = exe
    return compiled
