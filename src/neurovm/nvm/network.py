"""The neural VM: batched recurrent dynamics of paper eqs. 1-9 in PyTorch.

One tick, for B independent instances at once (the steps are in :mod:`neurovm.nvm.tick`)::

    gts(t+1)  = step(W_exe ipt(t))                                  # eq. 9, step at 1/2
    v_r(t+1)  = sigma(sum_C u_C(t) W_C v_src(C)(t))  if some u_C(t) = 1 for C into r  (eq. 6)
              = v_r(t)                               otherwise (the layer holds its pattern)
    W_C(t+1)  = W_C(t) + l_C(t) (v_dst - W_C v_src) v_src^T / N    # eq. 4, eq. 7

(eq. 1 is one gated recall; eq. 2 and eq. 3 one gated store.) Gates are the gts neurons' values
(eq. 8: [..., u_C, ..., l_C, ...] = v_gts) computed by the network. Decoding never feeds back:
it is used for traces and results only. The halting check reads the ``halt`` gate neuron.

Gradients flow from any layer at any tick to the initial weights of any connection passed in
``weights`` with ``requires_grad`` (the gate layer is a step function, so it is detached).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence

import torch

from neurovm.errors import NeurovmError, show
from neurovm.nvm import tick
from neurovm.nvm.capacity import check_real_precision
from neurovm.nvm.compile import CompiledNVM
from neurovm.nvm.learning import TANH1
from neurovm.nvm.record import FaultWatch, Recorder, Recording
from neurovm.nvm.result import NVMRun, decode_rows
from neurovm.trace import (
    DEFAULT_MAX_TICKS,
    InputSource,
    InputStream,
    Trace,
    check_input,
    checked_bool,
    checked_count,
    checked_outputs,
    initial_state,
)

__all__ = ["NVM", "NVMRun"]


class NVM:
    """A compiled NVM as tensors of one dtype on one device, ready to run batches."""

    def __init__(self, compiled: CompiledNVM, dtype: torch.dtype = torch.float32,
                 device: str | torch.device = "cpu", threads: int | None = 1):
        """``threads``: torch CPU threads while a batch runs (restored afterwards). The
        layers are small, so one thread is fastest and never fights other processes; None
        leaves torch's setting alone."""
        if not isinstance(compiled, CompiledNVM):  # (fuzz16 B1: a Program given)
            raise TypeError(f"NVM takes a compiled network (compile_program(program)), got "
                            f"{type(compiled).__name__}")
        self.compiled = compiled
        self.threads = None if threads is None else checked_count(threads, "threads", 1)
        if not isinstance(dtype, torch.dtype) or dtype not in (torch.float16, torch.float32,
                                                              torch.float64):
            raise TypeError(f"dtype must be torch.float16, float32 or float64, got {dtype!r}")
        self.dtype = dtype
        self.device = _checked_device(device)
        if self.device.type not in ("cpu", "cuda", "mps"):  # (fuzz22 C1: "meta" ran on)
            raise ValueError(f"device {device!r} cannot run the NVM: choose cpu, cuda, cuda:N "
                             "or mps (where this machine has them)")
        if (why := device_missing(self.device)) is not None:  # (api35 X2: mps, cuda:7)
            raise ValueError(f"device {show(device)}: {why}")
        prog = compiled.program
        self.conns = prog.connections
        self.halt_gate = compiled.gate_index["halt"]
        self.real = {r.name for r in prog.registers if r.real}
        # plain tensors even where built in torch.inference_mode() (api35 X11: a network
        # built there, or restack_nvm's cached one, failed every later run under autograd:
        # "Inference tensors cannot be saved for backward")
        with torch.inference_mode(False):
            self.weights = {k: _plain(w.to(dtype=dtype, device=self.device))
                            for k, w in compiled.weights.items()}
            self.exe_t = _plain(compiled.exe.T.contiguous().to(dtype=dtype, device=self.device))
            _memories_held_by(dtype, prog.memories)
            check_real_precision(compiled, self.weights, dtype)  # (valid17 A2)
            self._start_acts: dict[str, dict[str, torch.Tensor]] = {}
            self.init_acts = self.start_acts(None)
            boot = torch.zeros(compiled.num_gates, dtype=torch.bool)
            boot[compiled.gate_index["inc"]] = True
            self.boot = boot.to(self.device)
        self.reg_names = tuple(r.name for r in prog.registers)
        self._plans: dict[bytes, tick.Plan] = {}

    def start_acts(self, start: str | None) -> dict[str, torch.Tensor]:
        """Initial activities ``[N]`` of every register for the named program."""
        # (prog33 X2: '' ran the default program, a list was "unhashable type: 'list'")
        key = self.compiled.program.start(start).name
        if key not in self._start_acts:
            state = initial_state(self.compiled.program, start)
            with torch.inference_mode(False):  # (api35 X11: cached for later runs)
                self._start_acts[key] = {
                    n: _plain(self.compiled.encode_value(n, v).to(dtype=self.dtype,
                                                                  device=self.device))
                    for n, v in state.items()}
            _held_by(self.dtype, self._start_acts[key])
        return self._start_acts[key]

    def encode_input(self, register: str, symbol: str | None) -> torch.Tensor:
        """The input layer's pattern for ``symbol`` (checked against ``register``)."""
        codec = self.compiled.codecs.get("__in")
        if codec is None:  # (api35 X8: a bare KeyError '__in')
            raise ValueError("encode_input: the program has no `in` instruction to read input")
        if symbol is None:
            return torch.zeros(codec.size, dtype=self.dtype, device=self.device)
        check_input(self.compiled.program, register, symbol)
        return torch.from_numpy(codec.encode(symbol)).to(dtype=self.dtype, device=self.device)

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
        starts: str | Sequence[str | None] | None = None,
        inputs: InputSource | Sequence[InputSource | None] | None = None,
        check_every: int = 0,
        watch: bool = False,
    ) -> NVMRun:
        """Run ``batch`` instances until every one halts (or faults, or ``max_ticks``).

        ``weights`` overrides initial weights: ``[N, M]`` shared by all instances (e.g.
        trainable parameters) or ``[B, N, M]`` per instance (e.g. a problem's ``obj_at``).
        With ``record``, every register is decoded as it is written (symbol index, -1 when
        no symbol is within reach), for traces. ``starts``: the named program every
        instance runs (one name for all, or one per instance; None: the default program).
        ``inputs``: what the environment writes when ``in REG`` asks, per instance (a list)
        or, for ``batch == 1``, one source: symbols in order or ``f(tick, register)``.
        ``check_every`` (one instance, > 0): every that many ticks, stop as a fault if some
        register holds no symbol. ``watch`` (one instance): check every write (FaultWatch, or
        the recording's decoding), stop as a fault at most 64 ticks after the first bad one,
        ``ticks`` where it shows (a recorded run to there reports it, as the RVM does).
        """
        batch, max_ticks = _run_counts(batch, max_ticks, watch, check_every, record)
        outputs = checked_outputs(self.compiled.program, outputs)
        self._check_batch_fits(batch)
        t0 = time.perf_counter()
        grad = torch.is_grad_enabled()
        s = self._start(batch, weights, starts)
        # gradients are recorded only where some weight asks for them: else in-place updates
        s.grad = grad and any(w.requires_grad for w in s.W.values())
        streams = self._streams(batch, inputs)
        outs: dict[str, list] = {r: [[] for _ in range(batch)] for r in outputs}
        rec = Recorder(self, s.acts, watch) if record else None
        fw = FaultWatch(self) if watch and not record else None
        while True:
            if rec is not None:
                rec.tick(s.gb)
            anyf, allf = tick.gate_flags(s)
            plan = self._plan(anyf, allf)
            if tick.halting(s, plan, anyf, self.halt_gate) or s.t >= max_ticks:
                break
            gnext, new = self._tick(s, plan, streams, outs, rec)
            bad = fw.write(s.t, new) if fw is not None else rec.first_bad if rec else None
            if bad is not None:  # watched: the tick where the first undecodable write shows
                s.ticks[0], s.outcome[0] = bad, "fault"
                break
            s.set_gates(gnext)
            s.t += 1
            if check_every and s.t % check_every == 0 and (off := self._left_symbols(s)):
                s.ticks[0], s.outcome[0], s.extra["checked"] = s.t, "fault", off
                break
        message = self._fault_message(s, fw, rec, streams[0])
        return NVMRun(self, batch, [t if t >= 0 else s.t for t in s.ticks], s.outcome, s.acts,
                      s.W, outs, rec.finish() if rec is not None else None,
                      time.perf_counter() - t0, message, [st.dry for st in streams],
                      (weights, starts, [[x for *_, x in st.consumed] for st in streams]))

    def _fault_message(self, s: tick.RunState, fw: FaultWatch | None, rec: Recorder | None,
                       stream: InputStream) -> str:
        """Instance 0's fault: its input run dry (fuzz24 B2: the cause, as the RVM names it,
        not "register 'r0' undecodable"), else the watch's or the recording's first bad write."""
        message = self._watched_fault(s, fw) if fw is not None else _recorded_fault(s, rec)
        if off := s.extra.get("checked"):  # (trace32 X6: it said "no gate open at tick 3")
            message = (f"register {off!r} undecodable at tick {s.t} (check_every); a recorded "
                       "run (--trace) finds the tick of the fault")
        if rec is not None:  # (diff36 X1: its trace may end at an earlier fault than the run
            return message  # went on to; NVMRun.result names a dry input against the trace)
        return (stream.dry_fault(s.ticks[0]) or message) if s.outcome[0] == "fault" else message

    @staticmethod
    def _watched_fault(s: tick.RunState, fw: FaultWatch) -> str:
        """A watched run's fault (also where the run ended as a fault of its own after the
        bad write): instance 0's tick set to the tick the write was made; its message."""
        fw.finish()
        # (a bad write at the tick the run ended on, as a fault of its own (no gate open
        # next), is its cause: valid19 B3, "tick 64: no gate open" beside "tick 63: 'ipt'")
        if fw.fault is None or (s.outcome[0] == "fault" and fw.fault[0] > s.ticks[0]):
            return ""
        s.ticks[0], s.outcome[0] = fw.fault[0], "fault"
        return f"tick {fw.fault[0]}: register {fw.fault[1]!r} undecodable"

    def _tick(self, s: tick.RunState, plan: tick.Plan, streams, outs: dict,
              rec: Recorder | None) -> tuple:
        """Steps 1-3 of a tick (module tick): the next gate bits and the registers written."""
        gnext = tick.next_gates(s, self.exe_t)
        fed = tick.read_inputs(s, plan, streams, self.encode_input) if plan.inputs else {}
        new = tick.recalls(s, plan, self.dtype)
        new.update(fed)
        tick.stores(s, plan, s.grad)
        if outs:
            tick.collect_outputs(s, plan, new, outs)
        s.acts.update(new)
        if rec is not None:
            rec.write(new, s.t)
        return gnext, new

    def _left_symbols(self, s: tick.RunState) -> str | None:
        """The first symbolic register of instance 0 that is undecodable now, or None."""
        codecs = self.compiled.codecs
        return next((n for n, v in s.acts.items() if n in codecs and n not in self.real
                     and int(codecs[n].decode_batch(v[:1], margins=False)[0][0]) < 0), None)

    @staticmethod
    def _streams(B: int, inputs) -> list[InputStream]:
        if inputs is None:
            return [InputStream() for _ in range(B)]
        if B == 1 and (callable(inputs) or not isinstance(inputs, (list, tuple))
                       or all(isinstance(x, str) for x in inputs)):
            return [InputStream(inputs)]
        if callable(inputs):  # (fuzz26 A10: "object of type 'function' has no len()")
            raise TypeError(f"inputs: a function is one source: for a batch of {B}, give a"
                            f" list of {B} (one per instance)")
        if not hasattr(inputs, "__len__"):  # a generator of per-instance sources: its first B
            if not hasattr(inputs, "__iter__"):
                raise TypeError(f"inputs: one source per instance expected for a batch of {B},"
                                f" got {type(inputs).__name__}")
            inputs = list(itertools.islice(inputs, B + 1))
        if len(inputs) != B or any(isinstance(x, str) for x in inputs):
            raise ValueError(f"inputs: one source (a list of symbols, or a function) per"
                             f" instance expected for a batch of {B}")
        return [InputStream(x) for x in inputs]

    def _start(self, B: int, weights: dict[str, torch.Tensor] | None,
               starts: str | Sequence[str | None] | None = None) -> tick.RunState:
        """Initial weights (overrides cast; private copies of plastic ones, so stores never
        touch the caller's tensors), activities and the boot gates of a batch of ``B``."""
        W: dict[str, torch.Tensor] = dict(self.weights)
        if weights is not None and not isinstance(weights, dict):  # (fuzz23 C1: [1])
            raise TypeError(f"weights must be a dict of connection -> tensor, got "
                            f"{type(weights).__name__}")
        if not (starts is None or isinstance(starts, (str, list, tuple))):  # (starts=5)
            raise TypeError(f"starts must be a program name or one per instance, got {starts!r:.40}")
        for k, w in (weights or {}).items():
            if k not in W:
                raise ValueError(f"weights: {k!r:.40} is not a connection of the program; "
                                 f"it has {', '.join(sorted(W))}")  # (fuzz23 C2: a KeyError)
            shape = tuple(W[k].shape)
            if not isinstance(w, torch.Tensor) or not (
                    tuple(w.shape) == shape or tuple(w.shape) == (B, *shape)):
                got = tuple(w.shape) if isinstance(w, torch.Tensor) else type(w).__name__
                raise ValueError(f"weights[{k!r}]: a tensor of shape {shape} (shared) or "
                                 f"{(B, *shape)} (one per instance) expected, got {got}")
            _check_weight_kind(k, w)
            W[k] = w.to(dtype=self.dtype, device=self.device)
        if B == 1:
            W = {k: (w[0] if w.dim() == 3 else w) for k, w in W.items()}
        for c in self.conns:
            if c.plastic:
                w = W[c.name]
                W[c.name] = w.expand(B, *w.shape).clone() if (B > 1 and w.dim() == 2) else w.clone()
        if starts is None or isinstance(starts, str):
            acts = {n: v.expand(B, -1).clone() for n, v in self.start_acts(starts).items()}
        else:
            if len(starts) != B:
                raise ValueError(f"starts: one program per instance expected, got {len(starts)} for {B}")
            per = [self.start_acts(x) for x in starts]
            acts = {n: torch.stack([p[n] for p in per]) for n in self.init_acts}
        return tick.RunState(
            W=W,
            acts=acts,
            gb=self.boot.expand(B, -1).clone(),
            halted=torch.zeros(B, dtype=torch.bool, device=self.device),
            ticks=[-1] * B,
            outcome=["limit"] * B,
            batch=B,
            inv_tanh1=torch.tensor(1.0 / TANH1, dtype=self.dtype),
        )

    def _plan(self, anyf, allf) -> tick.Plan:
        key = anyf.tobytes() if anyf is allf else anyf.tobytes() + allf.tobytes()
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = tick.make_plan(
                self.conns, self.real, self.halt_gate, anyf, allf
            )
        return plan

    # ------------------------------------------------------------------ decoding
    def _check_batch_fits(self, batch: int) -> None:
        """A batch's per-instance state (activities, plastic weights) within the build limit
        (fuzz16 A2: batch=10**9 was torch's allocation error)."""
        from neurovm.machine import format_bytes, max_build_bytes

        plastic = sum(self.weights[c.name].numel() for c in self.conns if c.plastic)
        acts = sum(v.numel() for v in self.init_acts.values())
        need = batch * (plastic + acts) * torch.finfo(self.dtype).bits // 8
        if need > (limit := max_build_bytes()):
            raise NeurovmError(f"a batch of {batch} instances needs {format_bytes(need)} of "
                               f"state, past the build limit {format_bytes(limit)} "
                               "(NEUROVM_MAX_BUILD_BYTES): run fewer at a time")

    def decode_rows(self, rows: Recording, b: int, ticks: int, outcome: str) -> Trace:
        return decode_rows(self, rows, b, ticks, outcome)


def _plain(t: torch.Tensor) -> torch.Tensor:
    """``t``, or a plain copy of a tensor made in inference mode (api35 X11)."""
    return t.clone() if t.is_inference() else t


def _check_weight_kind(k: str, w: torch.Tensor) -> None:
    """(fuzz26 A11: a sparse or meta tensor failed inside torch, a complex or bool one ran.)"""
    if w.layout != torch.strided or w.is_meta or not w.is_floating_point():
        got = "a meta tensor" if w.is_meta else str(
            w.layout if w.layout != torch.strided else w.dtype).removeprefix("torch.")
        raise TypeError(f"weights[{k!r}] must be a dense real floating-point tensor, got {got}")


def _recorded_fault(s: tick.RunState, rec: Recorder | None) -> str:
    """A watched recorded run that stopped at its first bad write: that write's message, as
    the unrecorded run says it (valid19 B3: the recording ends before the write shows, and
    its trace said "tick 64: no gate open" where the unrecorded run named tick 63's)."""
    if rec is not None and rec.first_bad is not None and s.ticks[0] == rec.first_bad:
        return f"tick {rec.first_bad - 1}: register {rec.bad_register!r} undecodable"
    return ""


def _run_counts(batch, max_ticks, watch: bool, check_every: int,
                record: bool) -> tuple[int, int]:
    """``batch`` and ``max_ticks`` of :meth:`NVM.run`, checked; ``watch`` and ``check_every``
    look at one instance, so with more a ValueError (valid15 B4: they were ignored).
    ``record`` and ``watch`` are True or False (fuzz28 F1: "no" and NaN were taken as True)."""
    checked_bool(record, "record")
    checked_bool(watch, "watch")
    batch = checked_count(batch, "batch", 1)
    max_ticks = checked_count(max_ticks, "max_ticks")
    checked_count(check_every, "check_every")  # (fuzz22 C1: -1 and 0.5 were taken)
    if batch > 1 and (watch or check_every):
        raise ValueError(f"{'watch' if watch else 'check_every'} checks one instance's "
                         f"writes: run batch=1, not {batch}")
    return batch, max_ticks



def _checked_device(device) -> torch.device:
    """``device`` of :class:`NVM`: a torch.device or its name, as one line (fuzz28 F1: None
    gave a NeurovmError holding torch's 10-line "invalid combination of arguments")."""
    if isinstance(device, bool) or not isinstance(device, (str, torch.device, int)):
        raise TypeError("device must be a torch device or its name (cpu, cuda, cuda:N, mps), "
                        f"got {show(device)}")
    try:
        return torch.device(device)
    except (RuntimeError, TypeError, ValueError) as e:
        first = (str(e).strip().splitlines() or [""])[0]
        raise ValueError(f"device {show(device)}: not a torch device ({first})") from None


def device_missing(dev: torch.device) -> str | None:
    """Why this machine cannot run on ``dev`` (the library's and ``--device``'s one rule:
    api35 X2, ``mps`` without one was torch's RuntimeError, ``cuda:7`` of one failed later)."""
    if dev.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            return "this machine has no CUDA device; use cpu"
        if dev.index is not None and dev.index >= count:
            return f"this machine has {count} CUDA device(s), cuda:0..cuda:{count - 1}"
    mps = getattr(torch.backends, "mps", None)
    if dev.type == "mps" and (mps is None or not mps.is_available()):
        return "this machine has no MPS device; use cpu"
    if dev.type == "cpu" and dev.index not in (None, 0):
        return "the CPU device is cpu (or cpu:0)"
    return None


def _range_error(dtype: torch.dtype, what: str) -> NeurovmError:
    top = torch.finfo(dtype).max
    return NeurovmError(f"{what}: a value beyond {str(dtype).split('.')[-1]}'s range "
                        f"(+-{top:.3g}); use a wider --dtype (float64) or smaller values")


def _memories_held_by(dtype: torch.dtype, memories: dict) -> None:
    """Every real vector of a .memory within ``dtype``'s range (fuzz16 A1: 3.5e38 became
    +inf in float32 and the run reported it with exit 0), else a one-line NeurovmError."""
    top = torch.finfo(dtype).max
    for conn, table in memories.items():
        for key, v in table.items():
            if isinstance(v, tuple) and any(abs(x) > top for x in v):
                raise _range_error(dtype, f".memory {conn} {key}")


def _held_by(dtype: torch.dtype, acts: dict[str, torch.Tensor]) -> None:
    """Every start value finite in ``dtype`` (a real register's preset), else NeurovmError."""
    for name, t in acts.items():
        if not bool(torch.isfinite(t).all()):
            raise _range_error(dtype, f"the start value of register {name!r}")
