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
    .codec r0 random x16            ; random ±1 codes, 16 neurons per symbol
    .heap 64                        ; addressable memory: registers hp (address), hv (value)
    .program fast main r0=b0        ; a named program: entry label and preset registers

    main:                           ; execution starts at `main` if present, else at the top
        put loc l0_0
        call free_spot
        mov r0 obj | recall above   ; several data operations in one tick
        halt

Instructions: ``mov DST SRC``, ``put DST SYMBOL``, ``recall CONN``, ``store CONN``,
``call LABEL|REG``, ``ret``, ``rin`` (return if ``jmp`` holds ``nil``), ``jmp LABEL|REG``,
``cmp A B`` (``jmp`` <- ``eq`` or ``ne``), ``jeq LABEL``, ``jne LABEL``, ``push REG``,
``pop REG``, ``in REG`` (input from the environment), the heap's ``alloc``, ``nxt``,
``prv``, ``mem``, ``rem``, ``ref``, ``drf``, ``nop``, ``halt``. A ``halt`` is appended after
the last user instruction. docs/language.md documents each one.

The passes: parse (:mod:`~neurovm.asm.syntax`, directives in
:mod:`~neurovm.asm.directives`), labels, statement checks (:mod:`~neurovm.asm.checks`),
general-purpose symbols, layout (:mod:`~neurovm.asm.layout`), the complete machine and its
memories (:mod:`~neurovm.asm.complete`). Every user error raises NeurovmError as
``FILE:LINE:COL: message``.
"""

from __future__ import annotations

import os
from pathlib import Path

from neurovm import limits
from neurovm.asm import directives
from neurovm.asm.checks import Needs, check_tick, jump_registers_hold_labels
from neurovm.asm.complete import (
    core_connections,
    core_memories,
    derive_symbols,
    heap_cells,
    machine_registers,
)
from neurovm.asm.layout import Layout, lay_out
from neurovm.asm.program import Program, SourceLoc, Start
from neurovm.asm.syntax import Directive, Line, err, parse_line, tokenize
from neurovm.atomic import checked_path, read_at_most
from neurovm.errors import NeurovmError, show_path
from neurovm.machine import (
    Connection,
    MachineBuilder,
    MachineSpec,
    Register,
    Value,
    check_codec_size,
    next_pow2,
)
from neurovm.machine import max_build_bytes as build_limit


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
        derive_symbols(self.spec, needs.puts, self.file, self.seeds(needs))
        jump_registers_hold_labels(needs)
        self.check_flag(needs)
        lay = lay_out(self.lines, labels)
        registers = self.complete_registers(lay, needs)
        conns = core_connections(lay, needs, self.spec, self.file)
        mem = core_memories(lay, registers, conns, self.spec.stack_depth)
        self.user_memories(registers, mem, needs)
        starts, default = self.starts(lay, registers)
        order = ["ipt", "spt"] + [r for r in registers if r not in ("ipt", "spt")]
        return Program(
            machine=self.spec,
            code=tuple(lay.code),
            labels=dict(lay.labels),
            entry=starts[default].entry if default in starts else lay.labels.get("main", 0),
            memories=mem,
            connections=tuple(conns),
            registers=tuple(registers[r] for r in order),
            source_file=self.file,
            starts=starts,
            default_start=default,
        )

    def parse(self) -> None:
        """Pass 1: directives declare the machine as they come; code lines are kept."""
        t = self.text
        lines = t.count("\n") + t.count("\r") - t.count("\r\n") + (not t.endswith(("\n", "\r")))
        if lines > limits.MAX_PROGRAM_LINES:
            raise NeurovmError(f"{show_path(self.file)}: {lines:,} lines, over the "
                               f"{limits.MAX_PROGRAM_LINES:,} a program may have")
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
            symbols_anywhere={s for r in spec.registers.values() for s in r.symbols or ()} | {
                s for name, pairs in spec.memories.items() for pair in pairs.items()
                for s in pair if isinstance(s, str)} | {  # (valid21 B1: `.memory kind n1 odd`
                c.default for c in spec.connections.values()  # then `cmp r0 odd`: refused)
                if isinstance(c.default, str)},
            heap=self.decl.heap is not None,
        )
        for ln in self.lines:
            for tick in ln.ticks:
                check_tick(needs, tick)
        for name, (_, kind, loc, reg_tok, _) in self.decl.codecs.items():
            if name not in spec.registers and name not in ("ipt", "spt"):
                raise err(loc, reg_tok.col, f"unknown register {name!r}")
            if kind == "random" and name in needs.jumps_via:
                # valid15 A2: at x6-x8 a label's random code recalled a noisy ipt, whose
                # gates dropped `inc` ticks later: the NVM parted from the RVM with no word
                s, _ = needs.jumps_via[name]
                raise err(loc, reg_tok.col, f"{name!r} takes Hadamard codes only: "
                          f"'{s.op.text} {name}' (line {s.loc.line}) recalls ipt from it, and "
                          "ipt's codes must be clean (the gates are read from them and it is "
                          f"recalled from itself every tick); use .codec {name} SIZE")
        return needs

    def seeds(self, needs: Needs) -> dict[str, list[str]]:
        """Symbols general-purpose registers need besides what flows into them."""
        seeds: dict[str, list[str]] = {}
        if needs.flag_loc is not None:
            seeds["jmp"] = ["eq", "ne"]
        if self.decl.heap is not None:
            seeds["hv"] = ["nil", *heap_cells(self.decl.heap[0])]
        for _, presets, _, _ in self.decl.starts.values():
            for reg, sym in presets.items():
                seeds.setdefault(reg, []).append(sym)
        return seeds

    def check_flag(self, needs: Needs) -> None:
        s = needs.flag_loc
        syms = self.spec.registers["jmp"].symbols or ()
        if s is not None and not {"eq", "ne"} <= set(syms):
            raise err(s.loc, s.op.col, f"'{s.op.text}' needs symbols 'eq' and 'ne' in register"
                      " 'jmp'; add them to its .register (or leave jmp general purpose)")

    def complete_registers(self, lay: Layout, needs: Needs) -> dict[str, Register]:
        """The user's registers with their codecs, the firmware's, and ipt and spt."""
        registers = dict(self.spec.registers)
        registers["ipt"] = Register("ipt", tuple(str(a) for a in range(len(lay.code) + 1)))
        registers["spt"] = Register("spt", tuple(str(s) for s in range(self.spec.stack_depth + 1)))
        machine_registers(registers, needs, self.decl.heap[0] if self.decl.heap else None)
        ways = None
        for name, (size, kind, loc, reg_tok, size_tok) in self.decl.codecs.items():
            r = registers[name]
            if r.real:
                raise err(loc, reg_tok.col, f"register {name!r} is real-valued: it has no codec")
            n_syms = len(r.symbols or ())
            if size < 0:  # a factor (per mille) times the symbols
                size = max(1, -(-n_syms * -size // 1000))
            try:
                if kind == "hadamard":
                    check_codec_size(name, size, n_syms)
            except NeurovmError as e:
                raise err(loc, size_tok.col, str(e)) from None
            if kind == "random" and ways is None:  # (once: every random codec reads them)
                ways = _used_steps(self.spec, needs)
            way = _feeds_a_jump(ways, name, needs) if kind == "random" else None
            if kind == "random" and name == "jmp" and needs.reads_flag:
                # (valid19 A4: at x4 the noisy ipt of a branch dropped the gates, no word)
                way = "jeq, jne and rin recall ipt from its own codes"
            if way is not None and size < JUMP_KEY_NEURONS * n_syms:
                # valid16 A2: at x6-x12 a key left by `mov` recalled a noisy jmp, then `jne` a
                # noisy ipt: the NVM parted from the RVM, exit 0 (x16-x32 ran equal)
                raise err(loc, size_tok.col, f"{name!r}: {size} random neurons for {n_syms} "
                          f"symbols, and {way}: the jumps read ipt from there, so its keys "
                          f"need {JUMP_KEY_NEURONS} or more neurons per symbol "
                          f"(.codec {name} random x{JUMP_KEY_NEURONS}) or Hadamard codes")
            way = _feeds_a_real_key(self.spec, ways, name) if kind == "random" else None
            if way is not None:
                raise err(loc, size_tok.col, f"{name!r}: random codes, and {way}: a pattern "
                          "recalled from random codes is never clean and a real value has no "
                          "sigma to clean it (the traces must agree to 0.0001); "
                          f"use Hadamard codes (.codec {name} SIZE)")
            registers[name] = Register(name, r.symbols, size=size, code=kind)
        for r in registers.values():
            if r.size is not None and not r.real and r.code == "hadamard":
                check_codec_size(r.name, r.size, len(r.symbols or ()))
        return registers

    def starts(self, lay: Layout, registers: dict[str, Register]) -> tuple[dict[str, Start], str]:
        """The named programs (.program) and the default one: ``main`` (declared, or the
        ``main`` label), else the first declared, else address 0."""
        starts: dict[str, Start] = {}
        for name, (label, presets, loc, toks) in self.decl.starts.items():
            if label not in lay.labels or label.startswith("__"):
                raise err(loc, toks[1].col, f"unknown label {label!r} for program {name!r}")
            for tok in toks[2:]:
                reg, _, sym = tok.text.partition("=")
                r = registers.get(reg)
                if r is None or reg in ("ipt", "spt") or reg.startswith("__"):
                    why = (" (the machine's pointer: a .program starts at its label)"
                           if reg in ("ipt", "spt") else "")  # (fuzz21 C7)
                    raise err(loc, tok.col, f"unknown register {reg!r} in a preset{why}")
                if r.real:
                    raise err(loc, tok.col, f"register {reg!r} is real-valued; presets are symbols")
                if sym not in (r.symbols or ()):
                    raise err(loc, tok.col, f"preset {sym!r} is not a symbol of register {reg!r}")
            starts[name] = Start(name, lay.labels[label], dict(presets))
        implicit = "main" in lay.labels or not starts  # the main label, or address 0
        default = "main" if "main" in starts or implicit else next(iter(starts))
        return starts, default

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
                    loc = self.decl.connection_locs.get(c.name, self.file)
                    raise NeurovmError(
                        f"{loc}: connection {c.name!r} into real-valued register {c.dst!r}"
                        f" must bind every symbol of {c.src!r} (it is recalled); {missing[0]!r}"
                        " has no .memory"
                    )

    def check_memory(self, registers: dict[str, Register], symsets: dict[str, set[str]],
                     c: Connection, k: str | None, v: Value) -> None:
        loc = self.decl.memory_locs.get((c.name, k))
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
    if not isinstance(text, str):  # (fuzz17 B2: re's "cannot use a string pattern ...")
        raise TypeError(f"text must be the program as a str, got {type(text).__name__} "
                        "(assemble_file reads a file)")
    if isinstance(filename, os.PathLike):
        filename = os.fspath(filename)
    if not isinstance(filename, str):
        raise TypeError(f"filename must be a str, got {type(filename).__name__}")
    if machine is not None and not isinstance(machine, MachineSpec):
        raise TypeError(f"machine must be a MachineSpec or None, got {type(machine).__name__}")
    # the limit read once, before any line: a bad NEUROVM_MAX_BUILD_BYTES is the
    # environment's error, not the line's that first needed it (valid27: "prog:4:7: ...")
    max_build_bytes = build_limit(max_build_bytes)
    return _Asm(text, filename, machine, max_build_bytes).assemble()


def assemble_file(path, machine: MachineSpec | None = None,
                  max_build_bytes: int | None = None) -> Program:
    p = Path(path := checked_path(path))  # (api35 X7: None, 5)
    where = show_path(path)
    if str(path) == "":  # Path("") is "."
        raise NeurovmError("'': cannot read program: an empty file name")
    try:
        data = read_at_most(p, limits.MAX_PROGRAM_FILE_BYTES)
    except ValueError:  # an embedded NUL
        raise NeurovmError(f"{where}: cannot read program: not a valid path") from None
    except OSError as e:
        raise NeurovmError(f"{where}: cannot read program: {e.strerror}") from None
    if len(data) > limits.MAX_PROGRAM_FILE_BYTES:
        raise NeurovmError(f"{where}: larger than {limits.MAX_PROGRAM_FILE_BYTES // 2**20} MiB;"
                           " not a program file")
    try:
        text = data.decode("utf-8-sig")  # a byte-order mark is not the first token
    except UnicodeDecodeError as e:  # (fuzz20 C4: a Latin-1 comment was "not a text file")
        if b"\0" in data[:4096]:
            raise NeurovmError(f"{where}: not a text file") from None
        line = data.count(b"\n", 0, e.start) + 1
        raise NeurovmError(f"{where}: not UTF-8 text (byte 0x{data[e.start]:02x} at line "
                           f"{line}): save it as UTF-8") from None
    return assemble(text, str(p), machine, max_build_bytes)


__all__ = ["assemble", "assemble_file", "next_pow2"]


#: Random neurons per symbol a register needs when it writes a register the jumps read.
JUMP_KEY_NEURONS = 16


Ways = tuple[list, dict[str, list[tuple[str, str]]]]  # what :func:`_used_steps` gives


def _used_steps(spec, needs: Needs) -> Ways:
    """The connections some `recall` uses (between two registers) and, per register, where
    those and the executed `mov`s take its patterns: (next register, how). A connection or
    `.mov` the program never runs carries nothing (valid19 B2: one was counted)."""
    conns = [c for c in spec.connections.values() if c.src != c.dst and c.name in needs.recalled]
    steps: dict[str, list[tuple[str, str]]] = {}
    for c in conns:
        steps.setdefault(c.src, []).append((c.dst, f"connection {c.name!r}"))
    for src, dst in sorted(needs.movs_used):
        steps.setdefault(src, []).append((dst, f"`mov {dst} {src}`"))  # (as the code says it)
    # the firmware's ways (valid20 A1: random hp, `rem` into hv; A2: `cmp x s2` into jmp)
    for name, src, dst in (("__heap", "hp", "hv"), ("__ref", "hv", "hp")):
        if name in needs.recalled:
            steps.setdefault(src, []).append((dst, f"`{'rem' if src == 'hp' else 'drf'}`"))
    for r in needs.compared:
        steps.setdefault(r, []).append(("jmp", f"`cmp {r}`"))
    return conns, steps


def _first_way(steps, name: str, into: dict, stop: set[str]) -> tuple[str, str] | None:
    """The shortest way (breadth first) from ``name`` to a register of ``into``, one step or
    more, not through ``stop`` or the machine's own registers: (how, register)."""
    seen, todo = {name}, [(name, "")]
    while todo:
        here, how = todo.pop(0)
        for there, by in steps.get(here, ()):
            if there in seen or there.startswith("__") or there in stop:
                continue
            way = f"{how}, then {by}" if how else by
            if there in into:
                return way, there
            seen.add(there)
            todo.append((there, way))
    return None


def _feeds_a_jump(ways: Ways, name: str, needs: Needs) -> str | None:
    """How register ``name`` writes a register the jumps read (``jmp``, where ``jeq``/``jne``/
    ``rin`` read it, or a register ``jmp REG``/``call REG`` reads): a recalled connection from
    it, or a path of recalled connections and executed movs from it into a register with such
    a connection (valid17 A4: y -> x -> jmp at x12 parted; valid18 A2/A3: by a mov, and two
    steps up); or None. A mov straight into jmp is not counted (heap_list's `mov jmp hv` at
    x8 runs equal; it warns)."""
    jumps = {*(("jmp",) if needs.reads_flag else ()), *needs.jumps_via}
    conns, steps = ways
    into = {c.src: c for c in conns if c.dst in jumps}
    for c in conns:
        if c.src == name and c.dst in jumps and c.dst != name:
            return f"connection {c.name!r} recalls {c.dst} from it"
    found = _first_way(steps, name, into, jumps)
    if found is None:
        return None  # (a mov into jmp ran equal: heap_list's `mov jmp hv` at x8, tests)
    way, there = found
    return f"{way} writes {there!r}, from which {into[there].name!r} recalls {into[there].dst}"


def _feeds_a_real_key(spec, ways: Ways, name: str) -> str | None:
    """valid19 A2: random x -> `recall f` -> y (Hadamard) -> `recall emb` into a real register
    gave vectors 0.02-1.1 off at x8-x256 (float64 alike): y decodes right, but its pattern is
    a recall of a noisy key, and no sigma cleans a real value. How ``name`` reaches the keys of
    a recalled connection into a real register, one step or more; or None."""
    conns, steps = ways
    into = {c.src: c for c in conns if spec.registers[c.dst].real}
    reals = {r for r, reg in spec.registers.items() if reg.real}
    found = _first_way(steps, name, into, reals)
    if found is None:
        return None
    way, there = found
    return (f"{way} writes {there!r}, the keys of {into[there].name!r} into the real register "
            f"{into[there].dst!r}")
