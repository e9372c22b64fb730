"""Program + machine + memories -> initial NVM weights W(0) (paper §2.4.2, Figure 1A).

Every association, the program's own (``inc``, ``call``, ``put``, ``rin``, ``push``, ``pop``,
``mov``) and the application's, is written into its connection's weight matrix with one step
of the fast store-erase rule, starting from zero weights; ``exe`` gets one store per program
address, with the address's gate pattern (0/1 values) as the value. With Hadamard keys the
steps are applied all at once in closed form (:mod:`neurovm.nvm.closed_form`), equal to the
step-by-step weights to rounding. Weights are compiled in float64 and cast when a network
is built. The memory a build needs is estimated before anything is allocated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import torch

from neurovm.asm.program import Instruction, Program
from neurovm.errors import NeurovmError
from neurovm.machine import Value, check_build_bytes, next_pow2
from neurovm.nvm.capacity import check_capacity
from neurovm.nvm.closed_form import stored_weights
from neurovm.nvm.codec import Codec
from neurovm.nvm.learning import fast_store_erase
from neurovm.trace import UNDECODABLE

#: ``compile_memory(..., base=ZERO)``: start from zero weights without allocating them first.
ZERO = torch.zeros(0)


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
        if not isinstance(ins, Instruction):  # (api35 X8: "no attribute 'gate_names'")
            raise TypeError(f"ins must be an Instruction (program.code[i]), got {type(ins).__name__}")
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
                       base: torch.Tensor | None = None, sequential: bool = False) -> torch.Tensor:
        """Store ``pairs`` into ``connection`` with the fast store-erase rule, one step each.

        Starts from ``base`` (default: the compiled W(0) of the connection). This is how a
        problem instance becomes weights (paper §3.2: the NVM's input is initial weights).
        With orthogonal keys all steps are applied at once in closed form
        (:mod:`neurovm.nvm.closed_form`); ``sequential`` forces the step-by-step rule.
        """
        from neurovm.trace import checked_bool

        c = self.program.connection(connection)
        keys = self.codecs[c.src]
        dst = self.program.register(c.dst)
        sequential = checked_bool(sequential, "sequential")  # (api35 X8: "yes" was taken)
        if base is not None and base is not ZERO:
            base = self._matrix(c, base, "base")
        key_idx, table, val_idx = self._pair_arrays(connection, keys, dst, pairs)
        if base is ZERO:  # compiling from zero weights
            w = None if not sequential else torch.zeros(self.sizes[c.dst], self.sizes[c.src],
                                                        dtype=torch.float64)
        else:
            w = self.weights[connection] if base is None else base
        if not sequential:
            return stored_weights(keys, key_idx, table, val_idx, w, self.sizes[c.dst])
        w = w.double().clone()  # type: ignore[union-attr]
        for k, v in zip(key_idx, val_idx):
            w = fast_store_erase(w, torch.from_numpy(keys.patterns[k]), torch.from_numpy(table[v]))
        return w

    def _matrix(self, c, w: object, name: str) -> torch.Tensor:
        """``w`` as connection ``c``'s weights [N_dst, N_src] (a numpy array too), else a
        TypeError or ValueError naming it (api35 X8: torch's "mat1 and mat2 shapes cannot
        be multiplied", numpy's "no attribute 'double'")."""
        if isinstance(w, np.ndarray) and w.dtype.kind == "f":
            w = torch.from_numpy(w)
        if not (isinstance(w, torch.Tensor) and w.is_floating_point() and not w.is_complex()):
            raise TypeError(f"{name} must be a real floating-point tensor, got {type(w).__name__}")
        want = (self.sizes[c.dst], self.sizes[c.src])
        if tuple(w.shape) != want:
            raise ValueError(f"{name}: connection {c.name!r} has weights of shape {want}, got "
                             f"{tuple(w.shape)}")
        return w

    def _pair_arrays(self, connection: str, keys: Codec, dst, pairs: dict[str, Value]):
        """Key indices, a table of value rows and each pair's row in it."""
        key_idx = np.empty(len(pairs), dtype=np.int64)
        for i, k in enumerate(pairs):
            j = keys.index.get(k)  # type: ignore[arg-type]
            if j is None:
                raise NeurovmError(f"{connection}: key {k!r} is not a symbol of {keys.name!r}")
            key_idx[i] = j
        if dst.real:
            table = np.array([tuple(v) for v in pairs.values()], dtype=float).reshape(len(pairs), dst.size)
            return key_idx, table, np.arange(len(pairs))
        vals = self.codecs[dst.name]
        val_idx = np.empty(len(pairs), dtype=np.int64)
        for i, v in enumerate(pairs.values()):
            j = vals.index.get(v)  # type: ignore[arg-type]
            if j is None:
                raise NeurovmError(f"{connection}: value {v!r} is not a symbol of {dst.name!r}")
            val_idx[i] = j
        return key_idx, vals.patterns, val_idx

    def decode_memory(self, connection: str, w: torch.Tensor) -> dict[str, Value]:
        """Recall every key of ``connection`` from weights ``w`` and decode the values.

        A key that decodes to no symbol is left out (it holds nothing: never stored, no
        default), except a key of the program's initial memory: that one held a symbol, and
        crosstalk (random codes) wore it away, so it is reported as UNDECODABLE, not hidden.

        A symbolic value is decoded from what a recall of the clean key leaves in the layer,
        sigma(W k) as a tick computes it (eq. 5), not from the bare sum W k: prog34 X1, a
        heap cell never written whose sum a few stores had worn to a similarity under 0.5
        with `nil` was reported as ``?`` (``run --machine both``: "final memories differ",
        exit 1) where the machine's own `rem` of it read `nil` (traces equal)."""
        c = self.program.connection(connection)
        initial = self.program.memories.get(connection, {})
        keys = self.codecs[c.src]
        w = self._matrix(c, w, "w")
        out = w.detach().double().cpu() @ torch.from_numpy(keys.patterns).T  # [N_dst, S_src]
        dst = self.program.register(c.dst)
        if not dst.real:  # (a real layer's activation is the identity)
            out = out.tanh() / math.tanh(1.0)
        res: dict[str, Value] = {}
        for i, k in enumerate(keys.symbols):
            col = out[:, i].numpy()
            if dst.real:
                res[k] = tuple(float(x) for x in col)
            else:
                sym, _ = self.codecs[c.dst].decode(col)
                if sym is not None:
                    res[k] = sym
                elif k in initial:
                    res[k] = UNDECODABLE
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
                    max_build_bytes: int | None = None, threads: int | None = 1,
                    sequential: bool = False, strict_capacity: bool = True) -> CompiledNVM:
    """Build codecs and W(0) for every connection of ``program`` (plus extra ``memories``).

    The memory the build needs is estimated first (:func:`check_build`). ``threads``: torch
    CPU threads while compiling (restored afterwards; None leaves torch's setting alone):
    on a busy machine torch's default pool made every store far slower. ``sequential``
    applies the fast store-erase rule one association at a time (the reference the closed
    form is tested against; always so for random codes). A random codec too small for a
    stored association to recall its own value raises CapacityError
    (:func:`~neurovm.nvm.capacity.check_capacity`; ``strict_capacity=False``: a warning, to
    study such a network).
    """
    from neurovm.rvm import check_memories
    from neurovm.trace import checked_bool, checked_count, checked_seed

    if not isinstance(program, Program):  # (fuzz16 B1: AttributeError deep inside)
        raise TypeError(f"program must be an assembled Program, got {type(program).__name__}")
    checked_seed(seed)  # (fuzz18 B1: as every other seed)
    if threads is not None:
        checked_count(threads, "threads", 1)
    sequential = checked_bool(sequential, "sequential")  # (fuzz24 C3: "no" was taken as true)
    strict_capacity = checked_bool(strict_capacity, "strict_capacity")
    given: dict[str, dict[str, Value]] = {}
    if memories is not None:  # as run_rvm takes them (fuzz16 A4: an unknown one was dropped)
        if not isinstance(memories, dict):
            raise TypeError(f"memories must be a dict, got {type(memories).__name__}")
        given = {name: check_memories(program, name, pairs) for name, pairs in memories.items()}
    check_build(program, max_build_bytes)
    before = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        compiled = _compile(program, seed, memories, sequential)
        if any(cd.kind == "random" for cd in compiled.codecs.values()):  # too small?
            check_capacity(_with_memories(compiled, given),
                           strict=strict_capacity)
        return compiled
    finally:
        torch.set_num_threads(before)


def _with_memories(compiled: CompiledNVM, given: dict[str, dict[str, Value]]) -> CompiledNVM:
    """The compiled network as the capacity checks must see it: its program's memories
    those compiled in (prog33 X4: with ``memories=`` the checks recalled the program's own
    pairs from weights that held the given ones, and a key given another value was refused
    as a layer too small, at 64 random neurons per symbol for 3 symbols)."""
    if not given:
        return compiled
    prog = compiled.program
    merged = dict(prog.memories)
    for name, pairs in given.items():
        merged[name] = {**prog.memories.get(name, {}), **pairs}
    return replace(compiled, program=replace(prog, memories=merged))


def _compile(program: Program, seed: int, memories: dict[str, dict[str, Value]] | None,
             sequential: bool = False) -> CompiledNVM:
    rng = np.random.default_rng(seed)
    codecs: dict[str, Codec] = {}
    sizes: dict[str, int] = {}
    for r in program.registers:
        if r.real:
            sizes[r.name] = int(r.size or 0)
        else:
            codecs[r.name] = Codec(r.symbols or (), r.size, rng, name=r.name, kind=r.code)
            sizes[r.name] = codecs[r.name].size
    gate_index = {name: i for i, name in enumerate(program.gates)}
    compiled = CompiledNVM(program, codecs, sizes, {}, torch.zeros(0), gate_index, seed)
    for c in program.connections:
        pairs = dict(program.memories.get(c.name, {}))
        pairs.update((memories or {}).get(c.name, {}))
        compiled.weights[c.name] = compiled.compile_memory(c.name, pairs, ZERO, sequential)
    # exe: one store per program address, the address's gate pattern (0/1) as the value
    gates = np.stack([compiled.gate_vector(ins).numpy() for ins in program.code])  # [A, G]
    ipt = codecs["ipt"]
    addr = np.array([ipt.index[str(a)] for a in range(len(program.code))])
    if sequential:
        exe = torch.zeros(len(gate_index), sizes["ipt"], dtype=torch.float64)
        for a in range(len(program.code)):
            exe = fast_store_erase(exe, torch.from_numpy(ipt.patterns[addr[a]]), torch.from_numpy(gates[a]))
    else:
        exe = stored_weights(ipt, addr, gates, np.arange(len(addr)))
    compiled.exe = exe
    return compiled
