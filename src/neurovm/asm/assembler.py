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

Every user error raises NeurovmError as ``FILE:LINE:COL: message``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from neurovm.asm.program import Instruction, Program, SourceLoc
from neurovm.errors import NeurovmError
from neurovm.machine import (
    NAME_RE,
    SYMBOL_RE,
    Connection,
    MachineBuilder,
    MachineSpec,
    Register,
    Value,
    check_codec_size,
    next_pow2,
)

TOKEN_RE = re.compile(r"\[[^\]]*\]?|\||[^\s|\[]+")
DATA_OPS = ("mov", "put", "recall", "store")
CONTROL_OPS = ("call", "ret", "rin", "push", "pop", "nop", "halt")
NOT_NIL, YES_NIL = "__not_nil", "__yes_nil"


@dataclass
class Tok:
    text: str
    col: int  # 1-based


@dataclass
class Stmt:
    op: Tok
    args: list[Tok]
    loc: SourceLoc


@dataclass
class Line:
    label: str | None
    label_loc: SourceLoc | None
    ticks: list[list[Stmt]] = field(default_factory=list)  # [] or [stmts of one tick]


class _Asm:
    def __init__(self, text: str, filename: str, machine: MachineSpec | None):
        self.text = text
        self.file = filename
        self.builder = MachineBuilder(machine)
        self.memory_locs: dict[tuple[str, str], SourceLoc] = {}
        self.codec_sizes: dict[str, tuple[int, SourceLoc]] = {}
        self.lines: list[Line] = []

    # ------------------------------------------------------------------ errors
    def err(self, loc: SourceLoc, col: int | None, msg: str) -> NeurovmError:
        return NeurovmError(f"{loc.file}:{loc.line}:{col or loc.col}: {msg}")

    # ------------------------------------------------------------------ pass 1: parse
    def parse(self) -> None:
        for lineno, raw in enumerate(self.text.splitlines(), start=1):
            code = re.split(r"[;#]", raw, maxsplit=1)[0]
            toks = [Tok(m.group(0), m.start() + 1) for m in TOKEN_RE.finditer(code)]
            if not toks:
                continue
            loc = SourceLoc(self.file, lineno, toks[0].col, raw)
            if toks[0].text.startswith("."):
                self.directive(toks, loc)
                continue
            label = None
            label_loc = None
            if toks[0].text.endswith(":"):
                label = toks[0].text[:-1]
                label_loc = loc
                if not NAME_RE.match(label):
                    raise self.err(loc, toks[0].col, f"bad label name {label!r}")
                if label in (NOT_NIL, YES_NIL):
                    raise self.err(loc, toks[0].col, f"label {label!r} is reserved for the machine's rin firmware")
                toks = toks[1:]
            elif len(toks) > 1 and toks[1].text == ":":
                raise self.err(loc, toks[1].col, "no space allowed before ':' of a label")
            line = Line(label, label_loc)
            if toks:
                line.ticks.append(self.statements(toks, raw, lineno))
            self.lines.append(line)

    def statements(self, toks: list[Tok], raw: str, lineno: int) -> list[Stmt]:
        groups: list[list[Tok]] = [[]]
        for t in toks:
            if t.text == "|":
                groups.append([])
            else:
                groups[-1].append(t)
        stmts = []
        for g in groups:
            if not g:
                col = toks[-1].col if toks else 1
                raise self.err(SourceLoc(self.file, lineno, col, raw), col, "empty statement around '|'")
            stmts.append(Stmt(g[0], g[1:], SourceLoc(self.file, lineno, g[0].col, raw)))
        if len(stmts) > 1:
            for s in stmts:
                if s.op.text not in DATA_OPS:
                    raise self.err(
                        s.loc, s.op.col,
                        f"'{s.op.text}' cannot share a tick; only {', '.join(DATA_OPS)} can be"
                        " combined with '|'",
                    )
        return stmts

    def directive(self, toks: list[Tok], loc: SourceLoc) -> None:
        d, args = toks[0].text, toks[1:]
        b = self.builder
        try:
            if d == ".register":
                self.need(args, 1, loc, ".register NAME [SYMBOL ...]")
                b.register(args[0].text, [a.text for a in args[1:]] if len(args) > 1 else None)
            elif d == ".real":
                self.need(args, 2, loc, ".real NAME SIZE", exact=True)
                b.register(args[0].text, real=self.integer(args[1], loc))
            elif d == ".codec":
                self.need(args, 2, loc, ".codec REGISTER SIZE", exact=True)
                self.codec_sizes[args[0].text] = (self.integer(args[1], loc), loc)
            elif d == ".connection":
                self.need(args, 3, loc, ".connection NAME SRC DST [plastic] [default SYMBOL]")
                plastic, default = False, None
                rest = args[3:]
                i = 0
                while i < len(rest):
                    if rest[i].text == "plastic":
                        plastic = True
                    elif rest[i].text == "default" and i + 1 < len(rest):
                        default = rest[i + 1].text
                        i += 1
                    else:
                        raise self.err(loc, rest[i].col, f"unexpected {rest[i].text!r} in .connection")
                    i += 1
                b.connection(args[0].text, args[1].text, args[2].text, plastic=plastic, default=default)
            elif d == ".mov":
                self.need(args, 2, loc, ".mov REGISTER REGISTER [...]")
                b.mov(*[a.text for a in args])
            elif d == ".memory":
                self.need(args, 3, loc, ".memory CONNECTION KEY VALUE", exact=True)
                value = self.value(args[2], loc)
                b.memory(args[0].text, {args[1].text: value})
                self.memory_locs[(args[0].text, args[1].text)] = SourceLoc(
                    loc.file, loc.line, args[1].col, loc.text
                )
            elif d == ".stack":
                self.need(args, 1, loc, ".stack DEPTH", exact=True)
                b.stack(self.integer(args[0], loc))
            else:
                raise self.err(loc, toks[0].col, f"unknown directive {d!r}")
        except NeurovmError as e:
            if str(e).startswith(f"{loc.file}:"):
                raise
            raise self.err(loc, loc.col, str(e)) from None

    def need(self, args: list[Tok], n: int, loc: SourceLoc, usage: str, exact: bool = False) -> None:
        if len(args) < n or (exact and len(args) != n):
            raise self.err(loc, loc.col, f"usage: {usage}")

    def integer(self, tok: Tok, loc: SourceLoc) -> int:
        try:
            return int(tok.text)
        except ValueError:
            raise self.err(loc, tok.col, f"expected an integer, got {tok.text!r}") from None

    def value(self, tok: Tok, loc: SourceLoc) -> Value:
        t = tok.text
        if t.startswith("["):
            if not t.endswith("]"):
                raise self.err(loc, tok.col, "unterminated vector '['")
            try:
                return tuple(float(x) for x in t[1:-1].replace(",", " ").split())
            except ValueError:
                raise self.err(loc, tok.col, f"bad vector {t!r}") from None
        return t

    # ------------------------------------------------------------------ pass 2: check & derive
    def assemble(self) -> Program:
        self.parse()
        spec = self.builder.spec
        regs = spec.registers
        labels: dict[str, SourceLoc] = {}
        for ln in self.lines:
            if ln.label is not None:
                if ln.label in labels:
                    raise self.err(
                        ln.label_loc, None,  # type: ignore[arg-type]
                        f"duplicate label {ln.label!r} (first defined at line {labels[ln.label].line})",
                    )
                labels[ln.label] = ln.label_loc  # type: ignore[assignment]

        used_conns = {s.args[0].text for ln in self.lines for tick in ln.ticks for s in tick
                      if s.op.text == "recall" and s.args}
        movs_used: set[tuple[str, str]] = set()
        puts: dict[str, set[str]] = {}
        stashes: set[str] = set()
        mov_ok = {(a, b) for g in spec.mov_groups for a in g for b in g if a != b}
        for ln in self.lines:
            for tick in ln.ticks:
                writes: dict[str, Stmt] = {}
                conns: set[str] = set()
                for s in tick:
                    for w in self.check_stmt(s, labels, mov_ok, movs_used, puts, stashes, conns):
                        if w in writes:
                            raise self.err(
                                s.loc, s.op.col,
                                f"register {w!r} is written twice in one tick",
                            )
                        writes[w] = s

        self.derive_symbols(spec, puts)
        for name, (size, loc) in self.codec_sizes.items():
            if name not in regs and name not in ("ipt", "spt"):
                raise self.err(loc, loc.col, f"unknown register {name!r}")

        # -------- lay out code addresses
        code: list[Instruction] = []
        addr_labels: dict[str, int] = {}
        calls: list[tuple[int, str]] = []  # (address of call instruction, label)
        put_lits: list[tuple[int, str, str]] = []  # (address, register, literal)
        has_rin = False
        for ln in self.lines:
            if ln.label is not None:
                addr_labels[ln.label] = len(code)
            for tick in ln.ticks:
                op = tick[0].op.text
                if op in DATA_OPS:
                    rec, sto = ["inc"], []
                    for s in tick:
                        c = self.data_connection(s)
                        (sto if s.op.text == "store" else rec).append(c)
                        if s.op.text == "put":
                            put_lits.append((len(code), s.args[0].text, s.args[1].text))
                    code.append(Instruction(tuple(rec), tuple(sto), loc=tick[0].loc, note=op))
                else:
                    s = tick[0]
                    if op == "call":
                        calls.append((len(code), s.args[0].text))
                    has_rin |= op == "rin"
                    code.extend(self.expand(s))
        code.append(Instruction(halt=True, note="halt (end)"))
        firmware_used = has_rin
        if firmware_used:
            addr_labels[NOT_NIL] = len(code)
            code.extend(self.expand_ret(None, "not_nil ret"))
            addr_labels[YES_NIL] = len(code)
            code.append(Instruction(("pop", "inc"), note="yes_nil pop"))
            code.extend(self.expand_ret(None, "yes_nil ret"))
        n = len(code)

        # -------- complete machine: core registers and materialized connections
        registers = dict(regs)
        registers["ipt"] = Register("ipt", tuple(str(a) for a in range(n + 1)))
        registers["spt"] = Register("spt", tuple(str(s) for s in range(spec.stack_depth + 1)))
        for name, (size, loc) in self.codec_sizes.items():
            r = registers[name]
            if r.real:
                raise self.err(loc, loc.col, f"register {name!r} is real-valued: it has no codec")
            try:
                check_codec_size(name, size, len(r.symbols or ()))
            except NeurovmError as e:
                raise self.err(loc, loc.col, str(e)) from None
            registers[name] = Register(name, r.symbols, size=size)
        for r in registers.values():
            if r.size is not None and not r.real:
                check_codec_size(r.name, r.size, len(r.symbols or ()))

        conns: list[Connection] = [
            Connection("inc", "ipt", "ipt", kind="core"),
            Connection("call", "ipt", "ipt", kind="core"),
            Connection("ret", "spt", "ipt", plastic=True, kind="core"),
            Connection("push", "spt", "spt", kind="core"),
            Connection("pop", "spt", "spt", kind="core"),
        ]
        if firmware_used:
            conns.append(Connection("rin", "jmp", "ipt", kind="core"))
        conns += list(spec.connections.values())
        for a, b in sorted(movs_used):
            conns.append(Connection(f"mov_{a}_{b}", a, b, kind="mov"))
        for r in sorted(puts):
            conns.append(Connection(f"put_{r}", "ipt", r, kind="put"))
        for r in sorted(stashes):
            conns.append(Connection(f"stash_{r}", "spt", r, plastic=True, kind="stash"))
        names = [c.name for c in conns]
        dup = {x for x in names if names.count(x) > 1}
        if dup:
            raise NeurovmError(f"{self.file}: connection name {min(dup)!r} clashes with a core connection")

        # -------- memories
        mem: dict[str, dict[str, Value]] = {c.name: {} for c in conns}
        mem["inc"] = {str(a): str(a + 1) for a in range(n)}
        mem["push"] = {str(s): str(s + 1) for s in range(spec.stack_depth)}
        mem["pop"] = {str(s): str(s - 1) for s in range(1, spec.stack_depth + 1)}
        for a, label in calls:
            mem["call"][str(a + 1)] = str(addr_labels[label])
        if firmware_used:
            mem["rin"] = {
                s: str(addr_labels[YES_NIL] if s == "nil" else addr_labels[NOT_NIL])
                for s in registers["jmp"].symbols or ()
            }
        for a, r, lit in put_lits:
            mem[f"put_{r}"][str(a + 1)] = lit
        for a, b in movs_used:
            dst_syms = set(registers[b].symbols or ())
            mem[f"mov_{a}_{b}"] = {s: s for s in registers[a].symbols or () if s in dst_syms}
        for cname, pairs in spec.memories.items():
            c = spec.connections[cname]
            for k, v in pairs.items():
                self.check_memory(registers, c, k, v)
                mem[cname][k] = v
        for c in spec.connections.values():
            if c.default is not None:
                self.check_memory(registers, c, None, c.default)
                for k in registers[c.src].symbols or ():
                    mem[c.name].setdefault(k, c.default)
            if registers[c.dst].real and c.name in used_conns:
                # a real layer has no codec: an unbound key would recall zeros unnoticed in
                # the NVM while the RVM faults, so every key must be bound
                missing = [k for k in registers[c.src].symbols or () if k not in mem[c.name]]
                if missing:
                    raise NeurovmError(
                        f"{self.file}: connection {c.name!r} into real-valued register {c.dst!r}"
                        f" must bind every symbol of {c.src!r}; {missing[0]!r} has no .memory"
                    )

        entry = addr_labels.get("main", 0)
        order = ["ipt", "spt"] + [r for r in registers if r not in ("ipt", "spt")]
        return Program(
            machine=spec,
            code=tuple(code),
            labels={k: v for k, v in addr_labels.items()},
            entry=entry,
            memories=mem,
            connections=tuple(conns),
            registers=tuple(registers[r] for r in order),
            source_file=self.file,
        )

    def check_memory(self, registers: dict[str, Register], c: Connection, k: str | None, v: Value) -> None:
        loc = self.memory_locs.get((c.name, k)) if k is not None else None
        where = f"{loc}: " if loc else f"{self.file}: "
        src, dst = registers[c.src], registers[c.dst]
        if k is not None and k not in (src.symbols or ()):
            raise NeurovmError(f"{where}memory key {k!r} is not a symbol of register {c.src!r} ({c.name})")
        if dst.real:
            if not isinstance(v, tuple) or len(v) != dst.size:
                raise NeurovmError(
                    f"{where}memory value of {c.name} must be a vector of {dst.size} numbers"
                )
        elif not isinstance(v, str) or v not in (dst.symbols or ()):
            what = "default" if k is None else "memory value"
            raise NeurovmError(f"{where}{what} {v!r} is not a symbol of register {c.dst!r} ({c.name})")

    # ------------------------------------------------------------------ statement checks
    def reg(self, tok: Tok, s: Stmt, symbolic: bool = True) -> Register:
        regs = self.builder.spec.registers
        if tok.text in ("ipt", "spt", "gts"):
            raise self.err(s.loc, tok.col, f"register {tok.text!r} is the machine's own; programs cannot use it here")
        if tok.text not in regs:
            raise self.err(s.loc, tok.col, f"unknown register {tok.text!r}")
        r = regs[tok.text]
        if symbolic and r.real:
            raise self.err(s.loc, tok.col, f"register {tok.text!r} is real-valued; '{s.op.text}' needs a symbolic register")
        return r

    def arity(self, s: Stmt, n: int, usage: str) -> None:
        if len(s.args) != n:
            col = s.args[n].col if len(s.args) > n else s.op.col
            raise self.err(s.loc, col, f"usage: {usage}")

    def check_stmt(self, s, labels, mov_ok, movs_used, puts, stashes, conns) -> list[str]:
        """Validate one statement; return the registers it writes."""
        op = s.op.text
        spec = self.builder.spec
        if op == "mov":
            self.arity(s, 2, "mov DST SRC")
            dst, src = self.reg(s.args[0], s), self.reg(s.args[1], s)
            if dst.name == src.name:
                raise self.err(s.loc, s.args[1].col, "mov from a register to itself")
            if (src.name, dst.name) not in mov_ok:
                raise self.err(
                    s.loc, s.op.col,
                    f"no mov connection from {src.name!r} to {dst.name!r}; declare both in a .mov group",
                )
            movs_used.add((src.name, dst.name))
            return [dst.name]
        if op == "put":
            self.arity(s, 2, "put DST SYMBOL")
            dst = self.reg(s.args[0], s)
            lit = s.args[1].text
            if not SYMBOL_RE.match(lit):
                raise self.err(s.loc, s.args[1].col, f"bad literal {lit!r}")
            if dst.symbols is not None and lit not in dst.symbols:
                raise self.err(s.loc, s.args[1].col, f"literal {lit!r} is not a symbol of register {dst.name!r}")
            if dst.symbols is None and not any(lit in (r.symbols or ()) for r in spec.registers.values()) \
                    and not (dst.name == "jmp" and lit == "nil"):
                raise self.err(
                    s.loc, s.args[1].col,
                    f"literal {lit!r} is not a symbol of any register; declare it in a .register",
                )
            puts.setdefault(dst.name, set()).add(lit)
            return [dst.name]
        if op in ("recall", "store"):
            self.arity(s, 1, f"{op} CONNECTION")
            name = s.args[0].text
            if name not in spec.connections:
                raise self.err(s.loc, s.args[0].col, f"unknown connection {name!r}")
            c = spec.connections[name]
            if name in conns:
                raise self.err(s.loc, s.args[0].col, f"connection {name!r} used twice in one tick")
            conns.add(name)
            if op == "store":
                if not c.plastic:
                    raise self.err(s.loc, s.args[0].col, f"connection {name!r} is not plastic; declare it 'plastic' to store into it")
                return []
            if c.dst == "ipt":  # every data tick already recalls `inc` into ipt
                raise self.err(s.loc, s.args[0].col, f"connection {name!r} writes 'ipt', which every data tick increments; programs cannot recall into it")
            return [c.dst]
        if op == "call":
            self.arity(s, 1, "call LABEL")
            if s.args[0].text not in labels:
                raise self.err(s.loc, s.args[0].col, f"unknown routine {s.args[0].text!r}")
            return []
        if op in ("ret", "rin", "nop", "halt"):
            self.arity(s, 0, op)
            return []
        if op in ("push", "pop"):
            self.arity(s, 1, f"{op} REGISTER")
            r = self.reg(s.args[0], s)
            stashes.add(r.name)
            return [r.name] if op == "pop" else []
        raise self.err(s.loc, s.op.col, f"unknown instruction {op!r}")

    def data_connection(self, s: Stmt) -> str:
        op = s.op.text
        if op == "mov":
            return f"mov_{s.args[1].text}_{s.args[0].text}"
        if op == "put":
            return f"put_{s.args[0].text}"
        return s.args[0].text

    # ------------------------------------------------------------------ expansions
    def expand(self, s: Stmt) -> list[Instruction]:
        op, loc = s.op.text, s.loc
        if op == "call":
            return [
                Instruction(("call", "push"), ("ret",), loc=loc, note=f"call {s.args[0].text}"),
                Instruction(("inc",), loc=loc, note="pad"),
            ]
        if op == "rin":
            return [
                Instruction(("rin", "push"), ("ret",), loc=loc, note="rin"),
                Instruction(("inc",), loc=loc, note="pad"),
            ]
        if op == "ret":
            return self.expand_ret(loc, "ret")
        if op == "push":
            r = s.args[0].text
            return [Instruction(("push", "inc"), (f"stash_{r}",), loc=loc, note=f"push {r}")]
        if op == "pop":
            r = s.args[0].text
            return [
                Instruction(("pop", "inc"), loc=loc, note=f"pop {r} 1/2"),
                Instruction((f"stash_{r}", "inc"), loc=loc, note=f"pop {r} 2/2"),
            ]
        if op == "nop":
            return [Instruction(("inc",), loc=loc, note="nop")]
        assert op == "halt"
        return [Instruction(halt=True, loc=loc, note="halt")]

    @staticmethod
    def expand_ret(loc: SourceLoc | None, note: str) -> list[Instruction]:
        return [
            Instruction(("pop", "inc"), loc=loc, note=f"{note} 1/2"),
            Instruction(("ret",), loc=loc, note=f"{note} 2/2"),
            Instruction(("inc",), loc=loc, note="pad"),
        ]

    # ------------------------------------------------------------------ general-purpose symbols
    def derive_symbols(self, spec: MachineSpec, puts: dict[str, set[str]]) -> None:
        """Give every general-purpose register the union of what can flow into it."""
        regs = spec.registers
        gp = [r for r in regs.values() if r.general_purpose]
        sets: dict[str, list[str]] = {r.name: [] for r in gp}

        def add(name: str, syms) -> bool:
            cur = sets[name]
            new = [s for s in syms if s not in cur]
            cur.extend(new)
            return bool(new)

        if "jmp" in sets:
            add("jmp", ["nil"])
        for r, lits in puts.items():
            if r in sets:
                add(r, sorted(lits))
        for c in spec.connections.values():
            if c.dst in sets:
                vals = [v for v in spec.memories.get(c.name, {}).values() if isinstance(v, str)]
                if c.default is not None:
                    vals.append(c.default)
                add(c.dst, vals)
        changed = True
        while changed:
            changed = False
            for g in spec.mov_groups:
                for a in g:
                    if a not in sets:
                        continue
                    for b in g:
                        if b == a:
                            continue
                        syms = regs[b].symbols if regs[b].symbols is not None else sets.get(b, [])
                        changed |= add(a, list(syms))
        for name, syms in sets.items():
            if not syms:
                raise NeurovmError(
                    f"{self.file}: general-purpose register {name!r} can never hold a symbol;"
                    " give it symbols or put it in a .mov group"
                )
            regs[name] = Register(name, tuple(syms), size=regs[name].size)


def assemble(text: str, filename: str = "<program>", machine: MachineSpec | None = None) -> Program:
    """Assemble ``text`` (declarations + code) into a Program on ``machine`` (optional)."""
    return _Asm(text, filename, machine).assemble()


def assemble_file(path, machine: MachineSpec | None = None) -> Program:
    from pathlib import Path

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise NeurovmError(f"{p}: cannot read program: {e.strerror}") from None
    except UnicodeDecodeError:
        raise NeurovmError(f"{p}: not a text file") from None
    return assemble(text, str(p), machine)


__all__ = ["assemble", "assemble_file", "next_pow2"]
