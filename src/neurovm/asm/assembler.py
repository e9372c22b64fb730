"""Assembly text -> Program.

Syntax, one statement a line, ``;`` or ``#`` starts a comment::

    .register obj b0 b1 t0 nil      ; a register and its symbols
    .register r0                    ; general purpose: symbols derived from mov partners
    .real jnt 6                     ; a real-valued register (identity activation)
    .codec loc 64                   ; codec (layer) size of a register, a power of two
    .connection above loc loc default nil
    .connection obj_at loc obj plastic default nil
    .mov r0 r1 jmp obj loc          ; mov connections between every ordered pair
    .memory above l0_0 l0_1         ; an initial key -> value association
    .memory ik rest [0, 0, 0, 0, 0, 0]
    .stack 32                       ; stack depth

    main:                           ; execution starts at `main` if present, else at the top
        put loc l0_0
        call free_spot
        mov r0 obj | recall above   ; several data operations in one tick
        halt

Instructions: ``mov DST SRC``, ``put DST SYMBOL``, ``recall CONN``, ``store CONN``,
``call LABEL``, ``ret``, ``rin`` (return if ``jmp`` holds ``nil``), ``push REG``, ``pop REG``,
``nop``, ``halt``. A ``halt`` is appended after the last user instruction.

The passes: parse (:mod:`~neurovm.asm.syntax`, directives in
:mod:`~neurovm.asm.directives`), labels, statement checks (:mod:`~neurovm.asm.checks`),
general-purpose symbols, layout (:mod:`~neurovm.asm.layout`), the complete machine and its
memories (:mod:`~neurovm.asm.complete`). Every user error raises NeurovmError as
``FILE:LINE:COL: message``.
"""

from __future__ import annotations

from pathlib import Path

from neurovm.asm import directives
from neurovm.asm.checks import Needs, check_tick
from neurovm.asm.complete import core_connections, core_memories, derive_symbols
from neurovm.asm.layout import Layout, lay_out
from neurovm.asm.program import Program, SourceLoc
from neurovm.asm.syntax import Directive, Line, err, parse_line, tokenize
from neurovm.errors import NeurovmError
from neurovm.machine import (
    Connection,
    MachineBuilder,
    MachineSpec,
    Register,
    Value,
    check_codec_size,
    next_pow2,
)


class _Asm:
    def __init__(self, text: str, filename: str, machine: MachineSpec | None,
                 max_build_bytes: int | None = None):
        self.text = text
        self.file = filename
        self.decl = directives.Declarations(MachineBuilder(machine, max_build_bytes))
        self.lines: list[Line] = []

    @property
    def spec(self) -> MachineSpec:
        return self.decl.builder.spec

    # ------------------------------------------------------------------ passes
    def assemble(self) -> Program:
        self.parse()
        labels = self.collect_labels()
        needs = self.check_statements(labels)
        derive_symbols(self.spec, needs.puts, self.file)
        lay = lay_out(self.lines)
        registers = self.complete_registers(lay)
        conns = core_connections(lay, needs, self.spec, self.file)
        mem = core_memories(lay, registers, conns, self.spec.stack_depth)
        self.user_memories(registers, mem, needs)
        order = ["ipt", "spt"] + [r for r in registers if r not in ("ipt", "spt")]
        return Program(
            machine=self.spec,
            code=tuple(lay.code),
            labels=dict(lay.labels),
            entry=lay.labels.get("main", 0),
            memories=mem,
            connections=tuple(conns),
            registers=tuple(registers[r] for r in order),
            source_file=self.file,
        )

    def parse(self) -> None:
        """Pass 1: directives declare the machine as they come; code lines are kept."""
        for toks, loc in tokenize(self.text, self.file):
            item = parse_line(toks, loc)
            if isinstance(item, Directive):
                directives.apply(item, self.decl)
            else:
                self.lines.append(item)

    def collect_labels(self) -> dict[str, SourceLoc]:
        labels: dict[str, SourceLoc] = {}
        for ln in self.lines:
            if ln.label is None:
                continue
            if ln.label in labels:
                raise err(ln.label_loc, None,  # type: ignore[arg-type]
                          f"duplicate label {ln.label!r} (first defined at line {labels[ln.label].line})")
            labels[ln.label] = ln.label_loc  # type: ignore[assignment]
        return labels

    def check_statements(self, labels: dict[str, SourceLoc]) -> Needs:
        """Pass 2: every statement against the declared machine."""
        spec = self.spec
        needs = Needs(
            spec=spec,
            labels=set(labels),
            mov_ok={(a, b) for g in spec.mov_groups for a in g for b in g if a != b},
            symbols_anywhere={s for r in spec.registers.values() for s in r.symbols or ()},
        )
        for ln in self.lines:
            for tick in ln.ticks:
                check_tick(needs, tick)
        for name, (_, _, loc, reg_tok, _) in self.decl.codecs.items():
            if name not in spec.registers and name not in ("ipt", "spt"):
                raise err(loc, reg_tok.col, f"unknown register {name!r}")
        return needs

    def complete_registers(self, lay: Layout) -> dict[str, Register]:
        """The user's registers with their codec sizes, and the machine's ipt and spt."""
        registers = dict(self.spec.registers)
        registers["ipt"] = Register("ipt", tuple(str(a) for a in range(len(lay.code) + 1)))
        registers["spt"] = Register("spt", tuple(str(s) for s in range(self.spec.stack_depth + 1)))
        for name, (size, _, loc, reg_tok, size_tok) in self.decl.codecs.items():
            r = registers[name]
            if r.real:
                raise err(loc, reg_tok.col, f"register {name!r} is real-valued: it has no codec")
            try:
                check_codec_size(name, size, len(r.symbols or ()))
            except NeurovmError as e:
                raise err(loc, size_tok.col, str(e)) from None
            registers[name] = Register(name, r.symbols, size=size)
        for r in registers.values():
            if r.size is not None and not r.real:
                check_codec_size(r.name, r.size, len(r.symbols or ()))
        return registers

    def user_memories(self, registers: dict[str, Register], mem: dict[str, dict[str, Value]],
                      needs: Needs) -> None:
        """The declared associations and defaults, checked against the final symbol sets."""
        symsets = {name: set(r.symbols or ()) for name, r in registers.items()}
        for cname, pairs in self.spec.memories.items():
            c = self.spec.connections[cname]
            for k, v in pairs.items():
                self.check_memory(registers, symsets, c, k, v)
                mem[cname][k] = v
        for c in self.spec.connections.values():
            if c.default is not None:
                self.check_memory(registers, symsets, c, None, c.default)
                for k in registers[c.src].symbols or ():
                    mem[c.name].setdefault(k, c.default)
            if registers[c.dst].real and c.name in needs.recalled:
                # a real layer has no codec: an unbound key would recall zeros unnoticed in
                # the NVM while the RVM faults, so every key must be bound
                missing = [k for k in registers[c.src].symbols or () if k not in mem[c.name]]
                if missing:
                    raise NeurovmError(
                        f"{self.file}: connection {c.name!r} into real-valued register {c.dst!r}"
                        f" must bind every symbol of {c.src!r}; {missing[0]!r} has no .memory"
                    )

    def check_memory(self, registers: dict[str, Register], symsets: dict[str, set[str]],
                     c: Connection, k: str | None, v: Value) -> None:
        loc = self.decl.memory_locs.get((c.name, k)) if k is not None else None
        where = f"{loc}: " if loc else f"{self.file}: "
        dst = registers[c.dst]
        if k is not None and k not in symsets[c.src]:
            raise NeurovmError(f"{where}memory key {k!r} is not a symbol of register {c.src!r} ({c.name})")
        if dst.real:
            if not isinstance(v, tuple) or len(v) != dst.size:
                raise NeurovmError(f"{where}memory value of {c.name} must be a vector of {dst.size} numbers")
        elif not isinstance(v, str) or v not in symsets[c.dst]:
            what = "default" if k is None else "memory value"
            raise NeurovmError(f"{where}{what} {v!r} is not a symbol of register {c.dst!r} ({c.name})")


def assemble(text: str, filename: str = "<program>", machine: MachineSpec | None = None,
             max_build_bytes: int | None = None) -> Program:
    """Assemble ``text`` (declarations + code) into a Program on ``machine`` (optional).

    ``max_build_bytes`` bounds the memory the symbolic machine may need (default: the
    NEUROVM_MAX_BUILD_BYTES environment variable, else 4 GiB)."""
    return _Asm(text, filename, machine, max_build_bytes).assemble()


def assemble_file(path, machine: MachineSpec | None = None,
                  max_build_bytes: int | None = None) -> Program:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise NeurovmError(f"{p}: cannot read program: {e.strerror}") from None
    except UnicodeDecodeError:
        raise NeurovmError(f"{p}: not a text file") from None
    return assemble(text, str(p), machine, max_build_bytes)


__all__ = ["assemble", "assemble_file", "next_pow2"]
