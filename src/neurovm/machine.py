"""Machine descriptions: registers, connections and their initial key-value memories.

A machine is the symbolic side of the NVM (paper §2.4.1, Figure 5): registers hold one
symbol each (or a real vector, like ``jnt``), and directed connections between registers are
rewritable key-value tables. The same description feeds the reference VM (dicts) and the
neural VM (codecs and weight matrices).

Core registers and connections (``ipt``, ``spt``, ``jmp``; ``inc``, ``call``, ``ret``,
``rin``, ``push``, ``pop``, ``put_*``, ``mov_*``, ``stash_*``) are added by
:func:`neurovm.asm.assemble`; a user declares only the application's part, in Python with
:class:`MachineBuilder` or in the assembly source with ``.register`` / ``.connection`` /
``.mov`` / ``.memory`` directives.

Standard library only.
"""

from __future__ import annotations

import math
import numbers
import os
import re
from dataclasses import dataclass, field

from neurovm import limits
from neurovm.errors import NeurovmError, show
from neurovm.limits import DEFAULT_MAX_BUILD_BYTES

#: Register names the machine reserves for itself.
CORE_REGISTERS = ("ipt", "spt", "gts")
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
SYMBOL_RE = re.compile(r"^[A-Za-z0-9_.+\-]+$")
#: What SYMBOL_RE takes, for the messages that refuse a symbol (old35 O5: "is not a valid
#: symbol" and "bad literal '/'" named no rule; the 2019 NVM's addition used `/`)
SYMBOL_RULE = "a symbol is ASCII letters, digits and _ . + -"

Value = str | tuple[float, ...]

#: What the symbolic machine spends per symbol it creates (a string, dict entries), roughly.
SYMBOL_BYTES = 200


@dataclass(frozen=True)
class Register:
    """One register (a neural layer in the NVM).

    ``symbols`` is None for a general-purpose register whose symbols are derived from the
    registers it is ``mov``-connected to and the literals ``put`` into it. ``real`` registers
    hold a vector of ``size`` floats (identity activation), like the paper's ``jnt``.
    ``size`` for a symbolic register overrides the codec size (a power of two >= symbols).
    """

    name: str
    symbols: tuple[str, ...] | None = None
    real: bool = False
    size: int | None = None
    code: str = "hadamard"  # hadamard | random: how the NVM's codec draws the patterns

    @property
    def general_purpose(self) -> bool:
        return self.symbols is None and not self.real


@dataclass(frozen=True)
class Connection:
    """A directed key-value connection ``src -> dst``.

    ``plastic`` connections may be stored into while a program runs. ``default`` is the value
    recalled for every key of ``src`` that no memory binds (the paper's ``nil`` outside a
    mapping's domain); it is compiled as explicit associations.
    """

    name: str
    src: str
    dst: str
    plastic: bool = False
    default: Value | None = None  # a vector where dst is real
    kind: str = "user"  # one of CONNECTION_KINDS


#: What a connection is: the program's own (user), the machine's (core, mov, put, stash),
#: the heap's, or the environment's input (``in``).
CONNECTION_KINDS = ("user", "core", "heap", "input", "mov", "put", "stash")


#: Connection names the assembler gives the machine's own connections (the instruction
#: pointer's, the stack's, and one per jump register, mov pair, put register, stash).
CORE_NAMES = ("inc", "call", "ret", "push", "pop", "rin")
CORE_PREFIXES = ("jump_", "mov_", "put_", "stash_")


def _split_mov(text: str) -> tuple[str, str]:
    """Read ``A_B`` back: A ends at the first ``_`` after a leading ``__`` (if any)."""
    i = text.find("_", 2 if text.startswith("__") else 0)
    return (text[:i], text[i + 1:]) if i >= 0 else (text, "")


def mov_name(src: str, dst: str) -> str:
    """The connection a ``mov`` from ``src`` into ``dst`` uses: ``mov_SRC_DST`` where that
    reads back as this pair (no ``_`` in ``src`` but a leading ``__``, as ``mov_obj_jmp`` or
    ``mov___hf_hp``), else ``mov_LEN_SRC_DST`` (``LEN`` the length of ``src``, a digit where
    a register name cannot start). One name stands for one pair (A1 of asm31: ``x`` -> ``y_z``
    and ``x_y`` -> ``z`` were both ``mov_x_y_z`` and the program was refused)."""
    for what, name in (("src", src), ("dst", dst)):
        if not isinstance(name, str) or not name:
            kind = ValueError if isinstance(name, str) else TypeError
            raise kind(f"mov_name: {what} must be a register name (a non-empty str),"
                       f" got {name!r}")
    if _split_mov(f"{src}_{dst}") == (src, dst):
        return f"mov_{src}_{dst}"
    return f"mov_{len(src)}_{src}_{dst}"


@dataclass
class MachineSpec:
    """Registers, connections, mov groups and initial memories of a machine."""

    registers: dict[str, Register] = field(default_factory=dict)
    connections: dict[str, Connection] = field(default_factory=dict)
    mov_groups: list[tuple[str, ...]] = field(default_factory=list)
    memories: dict[str, dict[str, Value]] = field(default_factory=dict)
    stack_depth: int = 32

    def copy(self) -> MachineSpec:
        return MachineSpec(
            registers=dict(self.registers),
            connections=dict(self.connections),
            mov_groups=list(self.mov_groups),
            memories={k: dict(v) for k, v in self.memories.items()},
            stack_depth=self.stack_depth,
        )


class MachineBuilder:
    """Declare a machine in Python; every method validates and raises NeurovmError.

    >>> m = MachineBuilder()
    >>> _ = m.register("loc", ["l0", "l1", "nil"]).connection("right_of", "loc", "loc",
    ...     default="nil").memory("right_of", {"l0": "l1"})
    """

    def __init__(self, spec: MachineSpec | None = None, max_build_bytes: int | None = None):
        if spec is not None and not isinstance(spec, MachineSpec):  # (api35 X13: "no 'copy'")
            raise TypeError(f"spec must be a MachineSpec or None, got {type(spec).__name__}")
        self.spec = spec.copy() if spec is not None else MachineSpec()
        self.max_build_bytes = max_build_bytes
        # the flag register that `rin` reads; general purpose unless declared with symbols
        self.spec.registers.setdefault("jmp", Register("jmp"))

    def register(
        self,
        name: str,
        symbols: list[str] | tuple[str, ...] | None = None,
        *,
        real: int | None = None,
        size: int | None = None,
    ) -> MachineBuilder:
        _check_register_args(name, symbols, real, size)
        if not NAME_RE.match(name):
            raise NeurovmError(f"register name {name!r} is not an identifier")
        if name in CORE_REGISTERS or name.startswith("__"):
            raise NeurovmError(f"register name {name!r} is reserved for the machine"
                               " (so are all names starting with '__')")
        if name in self.spec.registers and not (name == "jmp" and self.spec.registers[name] == Register("jmp")):
            raise NeurovmError(f"register {name!r} declared twice")
        if real is not None:
            if symbols is not None:
                raise NeurovmError(f"real-valued register {name!r} takes no symbols")
            if real < 1:
                raise NeurovmError(f"real-valued register {name!r} needs a size >= 1")
            check_build_bytes(8 * real, f"real-valued register {name!r} of {real} neurons",
                              self.max_build_bytes)
            self.spec.registers[name] = Register(name, None, real=True, size=real)
            return self
        syms: tuple[str, ...] | None = None
        if symbols is not None:
            syms = tuple(symbols)
            seen: set[str] = set()
            for s in syms:
                if not SYMBOL_RE.match(s):
                    raise NeurovmError(f"symbol {s!r} of register {name!r} is not a valid symbol"
                                       f" ({SYMBOL_RULE})")
                if s in seen:
                    raise NeurovmError(f"register {name!r} lists symbol {s!r} twice")
                seen.add(s)
            if not syms:
                raise NeurovmError(f"register {name!r} needs at least one symbol")
        if size is not None:
            check_codec_size(name, size, len(syms) if syms else 1)
        self.spec.registers[name] = Register(name, syms, size=size)
        return self

    def connection(
        self,
        name: str,
        src: str,
        dst: str,
        *,
        plastic: bool = False,
        default: Value | None = None,
        kind: str = "user",
    ) -> MachineBuilder:
        from neurovm.limits import checked_bool

        # (api35 X13: plastic="no" made a plastic connection, kind="bogus" was taken, and a
        # name 5 failed in the regular expression)
        if not all(isinstance(x, str) for x in (name, src, dst)):
            raise TypeError(f"connection name, src and dst must be str, got {name!r:.30}, "
                            f"{src!r:.30}, {dst!r:.30}")
        plastic = checked_bool(plastic, "plastic")
        if kind not in CONNECTION_KINDS:
            raise ValueError(f"kind must be one of {', '.join(CONNECTION_KINDS)}, got {kind!r:.40}")
        self.check_new_connection(name)
        self.check_endpoint(name, src, source=True)
        self.check_endpoint(name, dst, source=False)
        self.spec.connections[name] = Connection(name, src, dst, plastic, default, kind)
        return self

    def check_new_connection(self, name: str) -> None:
        if not NAME_RE.match(name):
            raise NeurovmError(f"connection name {name!r} is not an identifier")
        if name.startswith("__") or name in CORE_NAMES or name.startswith(CORE_PREFIXES):
            raise NeurovmError(f"connection name {name!r} is reserved for the machine ("
                               f"{', '.join(CORE_NAMES)} and names starting with "
                               f"{', '.join(CORE_PREFIXES)} or __)")
        if name == "halt":  # (V30-A3: a gate neuron of that name is the machine's halt)
            raise NeurovmError("connection name 'halt' is reserved for the machine (the gate"
                               " that stops it)")
        if name in self.spec.connections:
            raise NeurovmError(f"connection {name!r} declared twice")

    def check_endpoint(self, name: str, register: str, source: bool) -> None:
        """``register`` may be the source (key) or destination of connection ``name``."""
        if register not in self.spec.registers and register not in ("ipt", "spt"):
            raise NeurovmError(f"connection {name!r}: unknown register {register!r}"
                               + _declare_first(register))
        if source and register in self.spec.registers and self.spec.registers[register].real:
            raise NeurovmError(
                f"connection {name!r}: real-valued register {register!r} cannot be a key (source)"
            )

    def check_mov_member(self, r: str) -> None:
        if r not in self.spec.registers:
            raise NeurovmError(f"mov group: unknown register {r!r}" + _declare_first(r))
        if self.spec.registers[r].real:
            raise NeurovmError(f"mov group: real-valued register {r!r} cannot take part")

    def check_symbol_count(self, what: str, n: int) -> None:
        """The symbolic machine can hold ``n`` more symbols (``what`` names them)."""
        check_build_bytes(SYMBOL_BYTES * n, f"{what} ({n} symbols)", self.max_build_bytes)

    def mov(self, *registers: str) -> MachineBuilder:
        """Declare mov connections between every ordered pair of ``registers``."""
        for r in registers:
            self.check_mov_member(r)
        self.spec.mov_groups.append(tuple(dict.fromkeys(registers)))
        return self

    def memory(self, connection: str, pairs: dict[str, Value]) -> MachineBuilder:
        if connection not in self.spec.connections:
            raise NeurovmError(f"memory: unknown connection {connection!r} (a directive "
                               "names only what the lines above it declare)")
        self.spec.memories.setdefault(connection, {}).update(pairs)
        return self

    def stack(self, depth: int) -> MachineBuilder:
        import numbers  # (api35 X13: 2.5 failed in range(), True was a depth of 1)

        if isinstance(depth, bool) or not isinstance(depth, numbers.Integral):
            raise TypeError(f"stack depth must be an integer, got {depth!r:.40}")
        depth = int(depth)
        if depth < 1:
            raise NeurovmError(f"stack depth must be >= 1, got {depth}")
        self.check_symbol_count(f"a stack of depth {depth}", depth)
        self.spec.stack_depth = depth
        return self

    def build(self) -> MachineSpec:
        return self.spec.copy()


def _check_register_args(name, symbols, real, size) -> None:
    """cap32 X7: MachineBuilder.register's arguments of the wrong kind, a TypeError in one line
    (real=2.5 and real=True were taken, symbols="ab" read as 'a' and 'b', size=2.0 failed
    in a bitwise operator, a name 5 in the regular expression)."""
    if not isinstance(name, str):
        raise TypeError(f"register name must be a string, got {name!r:.40}")
    if symbols is not None and (not isinstance(symbols, (list, tuple))
                                or not all(isinstance(s, str) for s in symbols)):
        raise TypeError(f"symbols of register {name!r} must be a list or tuple of strings, "
                        f"got {symbols!r:.60}")
    for what, n in (("real", real), ("size", size)):
        if n is not None and (isinstance(n, bool) or not isinstance(n, numbers.Integral)):
            raise TypeError(f"{what} of register {name!r} must be an integer, got {n!r:.40}")


def check_codec_size(register: str, size: int, n_symbols: int) -> None:
    """Raise NeurovmError unless ``size`` is a power of two that holds ``n_symbols``."""
    if size < 1 or size & (size - 1):
        below = 1 << max(0, int(size).bit_length() - 1)  # (cap32 X5: which size would do)
        fits = [n for n in (below, 2 * below) if size >= 1 and n >= max(1, n_symbols)]
        use = " or ".join(f"{n:,}" for n in fits) if fits else f"{next_pow2(max(1, n_symbols)):,}"
        plural = "s" * (n_symbols != 1)
        raise NeurovmError(f"codec size {size} of register {register!r} is not a power of two;"
                           f" use {use} (a power of two, at least its {n_symbols} symbol{plural})")
    if size < n_symbols:
        raise NeurovmError(
            f"codec too small: register {register!r} has {n_symbols} symbols but size {size};"
            f" use a size of at least {next_pow2(n_symbols)}"
        )


def next_pow2(n: int) -> int:
    return 1 << max(0, (n - 1).bit_length())


def max_build_bytes(limit: int | None = None) -> int:
    """The build memory limit: ``limit`` if given, else NEUROVM_MAX_BUILD_BYTES, else
    :data:`DEFAULT_MAX_BUILD_BYTES`."""
    if limit is not None:  # (fuzz24 C3: "x" was int()'s error, -1 and 1.5 were taken)
        if isinstance(limit, bool) or not isinstance(limit, numbers.Integral):
            raise TypeError(f"max_build_bytes must be an integer, got {limit!r:.40}")
        if limit < 1:
            raise ValueError(f"max_build_bytes must be at least 1, got {limit}")
        return int(limit)
    env = os.environ.get("NEUROVM_MAX_BUILD_BYTES", "").strip()
    if not env:
        return DEFAULT_MAX_BUILD_BYTES
    n = limits.decimal(env)  # ASCII decimals, as the flags take numbers (no 1_000)
    if n is None or not math.isfinite(n) or n < 1 or n != int(n):  # (a whole number: 1.5
        # was 1 B, silently)
        raise NeurovmError(f"NEUROVM_MAX_BUILD_BYTES={show(env)} is not a number of bytes")
    return int(n)


def format_bytes(n: float) -> str:
    """``n`` bytes in B, KiB ... TiB; whole TiB counted exactly for any size."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    if n < 1024:
        return f"{n:.1f} TiB"
    return f"{int(n):,} TiB"


def check_build_bytes(need: int, what: str, limit: int | None = None) -> None:
    """Raise NeurovmError (one line, with the estimate) when ``need`` bytes exceed the
    build limit (see :func:`max_build_bytes`), before anything that large is allocated."""
    lim = max_build_bytes(limit)
    if need > lim:
        shown, cap = format_bytes(need), format_bytes(lim)
        if shown == cap:  # (just over: the rounded figures would read the same)
            shown, cap = f"{need:,} bytes", f"{lim:,} bytes"
        raise NeurovmError(
            f"{what} needs about {shown} of memory, over the build limit of"
            f" {cap}; make it smaller, or raise the limit"
            " (environment variable NEUROVM_MAX_BUILD_BYTES, or argument max_build_bytes)"
        )


def _declare_first(register: str) -> str:
    """valid19 B1: a directive sees only what the lines above it declare; `.mov hv r0` above
    `.heap` said "unknown register 'hv'" of a register the file declares."""
    if register in ("hp", "hv"):
        return " (.heap declares it: put the .heap line above this one)"
    if register in ("ipt", "spt"):  # (fuzz21 C7: as if a line could declare it)
        return (f" ({register!r} is the machine's {'instruction' if register == 'ipt' else 'stack'}"
                " pointer, moved by jumps, calls and returns: no .mov names it)")
    return " (a directive names only registers the lines above it declare)"

