"""The assembler's directives: machine declarations in the source (``.register`` ...).

Each handler reads its operands and declares through :class:`MachineBuilder`; an error
points at the operand that caused it (``FILE:LINE:COL``), or at the directive when an
operand is missing.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

from neurovm import limits
from neurovm.asm.program import SourceLoc
from neurovm.asm.syntax import Directive, Tok, err
from neurovm.errors import NeurovmError, show
from neurovm.machine import MachineBuilder, Value


@dataclass
class Declarations:
    """What directives declared beyond the builder's machine, with source locations."""

    builder: MachineBuilder
    # (connection, key) -> where its .memory pair is; (connection, None): its default
    memory_locs: dict[tuple[str, str | None], SourceLoc] = field(default_factory=dict)
    stack_line: int | None = None  # where .stack set the depth
    codecs: dict[str, tuple[int, str, SourceLoc, Tok, Tok]] = field(default_factory=dict)
    # .program NAME LABEL REG=SYM ...: name -> (label, presets, loc, operand tokens)
    starts: dict[str, tuple[str, dict[str, str], SourceLoc, list[Tok]]] = field(default_factory=dict)
    heap: tuple[int, SourceLoc, Tok] | None = None
    connection_locs: dict[str, SourceLoc] = field(default_factory=dict)  # its name's place


def at(d: Directive, tok: Tok | None, fn: Callable[[], object]) -> None:
    """Run a builder call; a NeurovmError it raises is located at ``tok`` (or ``d``)."""
    try:
        fn()
    except NeurovmError as e:
        raise err(d.loc, tok.col if tok is not None else d.name.col, str(e)) from None


def need(d: Directive, n: int, usage: str, exact: bool = False) -> None:
    if len(d.args) < n or (exact and len(d.args) != n):
        col = d.args[n].col if exact and len(d.args) > n else d.name.col
        raise err(d.loc, col, f"usage: {usage}")


_INTEGER = re.compile(r"-?[0-9]+")  # (a '-' to say why it is refused; no '+': fuzz15 F22)


def integer(d: Directive, tok: Tok) -> int:
    """An integer of ASCII digits (as the flags take them: no ``1_000``, no other scripts'
    digits), at most MAX_DIRECTIVE_DIGITS of them."""
    if not _INTEGER.fullmatch(tok.text):
        raise err(d.loc, tok.col, f"expected an integer, got {show(tok.text)}")
    if len(tok.text.lstrip("+-")) > limits.MAX_DIRECTIVE_DIGITS:
        raise err(d.loc, tok.col, f"{show(tok.text)} has more than {limits.MAX_DIRECTIVE_DIGITS}"
                  " digits; no machine that large can be built")
    return int(tok.text)


def number(text: str) -> float | None:
    """A finite decimal number (ASCII: ``8``, ``0.5``, ``1e-3``), else None."""
    x = limits.decimal(text) if text == text.strip() else None
    return x if x is not None and math.isfinite(x) else None


def value(d: Directive, tok: Tok) -> Value:
    t = tok.text
    if t.startswith("["):
        if not t.endswith("]"):
            raise err(d.loc, tok.col, "unterminated vector '['")
        items = [x.strip() for x in t[1:-1].split(",")] if "," in t else t[1:-1].split()
        nums = [number(x) for x in items]
        if any(x is None for x in nums):  # ("" is no number: [1,,2] and [1,] too)
            raise err(d.loc, tok.col, f"bad vector {show(t)}: finite numbers, separated by"
                      " commas or by spaces")
        return tuple(nums)  # type: ignore[arg-type]
    return t


def _register(d: Directive, decl: Declarations) -> None:
    need(d, 1, ".register NAME [SYMBOL ...]")
    name, syms = d.args[0], d.args[1:]
    seen: dict[str, Tok] = {}
    for s in syms:  # located here, not in the builder: the duplicate's own column
        if s.text in seen:
            raise err(d.loc, s.col, f"register {name.text!r} lists symbol {s.text!r} twice")
        seen[s.text] = s
    _not_the_heaps(d, name, decl)
    at(d, name, lambda: decl.builder.register(name.text, [s.text for s in syms] or None))


def _not_the_heaps(d: Directive, name: Tok, decl: Declarations) -> None:
    """A register declared after .heap under the name of one of the heap's registers is
    named as the heap's (fuzz15 F23, check15 K1: it read "declared twice")."""
    if decl.heap is not None and name.text in HEAP_REGISTERS:
        raise err(d.loc, name.col, f"{name.text!r} is the heap's register: .heap at line "
                  f"{decl.heap[1].line} declares hp and hv")


def _real(d: Directive, decl: Declarations) -> None:
    need(d, 2, ".real NAME SIZE", exact=True)
    _not_the_heaps(d, d.args[0], decl)
    size = integer(d, d.args[1])
    at(d, d.args[1], lambda: decl.builder.register(d.args[0].text, real=size))


def _codec(d: Directive, decl: Declarations) -> None:
    need(d, 2, ".codec REGISTER [random] SIZE")
    if d.args[1].text == "random":
        need(d, 3, ".codec REGISTER random SIZE|xFACTOR", exact=True)
        kind, size_tok = "random", d.args[2]
    else:
        need(d, 2, ".codec REGISTER SIZE", exact=True)
        kind, size_tok = "hadamard", d.args[1]
    if kind == "random" and size_tok.text.startswith("x"):  # neurons per symbol
        factor = number(size_tok.text[1:]) if size_tok.text[1:2] not in "+-" else None
        if factor is None:
            raise err(d.loc, size_tok.col, f"expected a factor like x8, got {show(size_tok.text)}")
        if not 0 < factor <= limits.MAX_CODEC_FACTOR:
            raise err(d.loc, size_tok.col, f"size factor must be > 0 and at most "
                      f"{limits.MAX_CODEC_FACTOR}, got {show(size_tok.text)}")
        size = -int(factor * 1000)  # resolved against the final symbol count (per mille)
        if size == 0:
            raise err(d.loc, size_tok.col, f"size factor {show(size_tok.text)} is under 0.001"
                      " neurons per symbol")
    else:
        size = integer(d, size_tok)
        if size < 1:
            raise err(d.loc, size_tok.col, f"codec size must be >= 1, got {size}")
    name = d.args[0].text
    if kind == "random" and name in ("ipt", "spt"):
        why = ("ipt is recalled from itself every tick and the gates are read from it"
               if name == "ipt" else "push and pop recall spt from itself")
        raise err(d.loc, d.args[1].col, f"{name!r} takes Hadamard codes only: {why}, so the "
                  f"crosstalk of random codes compounds with every step (use .codec {name} SIZE)")
    earlier = decl.codecs.get(name)
    if earlier is not None and (earlier[0], earlier[1]) != (size, kind):
        raise err(d.loc, d.args[0].col, f"the codec of {name!r} is already set at line "
                  f"{earlier[2].line}; give one .codec per register")
    decl.codecs[name] = (size, kind, d.loc, d.args[0], size_tok)


def _connection(d: Directive, decl: Declarations) -> None:
    need(d, 3, ".connection NAME SRC DST [plastic] [default SYMBOL|VECTOR]")
    plastic, default = False, None
    rest = d.args[3:]
    i = 0
    while i < len(rest):
        word = rest[i].text
        if (word == "plastic" and plastic) or (word == "default" and default is not None):
            raise err(d.loc, rest[i].col, f"{word!r} given twice in .connection")
        if word == "plastic":
            plastic = True
        elif word == "default" and i + 1 < len(rest):
            default = value(d, rest[i + 1])  # a vector into a real register (valid17 B1)
            decl.memory_locs[(d.args[0].text, None)] = SourceLoc(d.loc.file, d.loc.line,
                                                                 rest[i + 1].col, d.loc.text)
            i += 1
        else:
            raise err(d.loc, rest[i].col, f"unexpected {rest[i].text!r} in .connection")
        i += 1
    name, src, dst = d.args[:3]
    b = decl.builder
    at(d, name, lambda: b.check_new_connection(name.text))
    decl.connection_locs[name.text] = SourceLoc(d.loc.file, d.loc.line, name.col, d.loc.text)
    for r in (src, dst):
        at(d, r, lambda r=r: b.check_endpoint(name.text, r.text, source=r is src))
    at(d, name, lambda: b.connection(name.text, src.text, dst.text, plastic=plastic, default=default))


def _mov(d: Directive, decl: Declarations) -> None:
    need(d, 2, ".mov REGISTER REGISTER [...]")
    for a in d.args:
        at(d, a, lambda a=a: decl.builder.check_mov_member(a.text))
    decl.builder.mov(*[a.text for a in d.args])


def _memory(d: Directive, decl: Declarations) -> None:
    need(d, 3, ".memory CONNECTION KEY VALUE", exact=True)
    conn, key = d.args[0], d.args[1]
    v = value(d, d.args[2])
    first = decl.memory_locs.get((conn.text, key.text))
    if first is not None and decl.builder.spec.memories[conn.text][key.text] != v:
        raise err(d.loc, key.col, f"{conn.text} already has another .memory value for key "
                  f"{key.text!r} (line {first.line}); give each key one value")
    at(d, conn, lambda: decl.builder.memory(conn.text, {key.text: v}))
    decl.memory_locs[(conn.text, key.text)] = SourceLoc(d.loc.file, d.loc.line, key.col, d.loc.text)


def _stack(d: Directive, decl: Declarations) -> None:
    need(d, 1, ".stack DEPTH", exact=True)
    depth = integer(d, d.args[0])
    if decl.stack_line is not None and decl.builder.spec.stack_depth != depth:
        raise err(d.loc, d.args[0].col, f"the stack depth is already set to another value "
                  f"(line {decl.stack_line}); give one .stack")
    at(d, d.args[0], lambda: decl.builder.stack(depth))
    decl.stack_line = d.loc.line


def _program(d: Directive, decl: Declarations) -> None:
    need(d, 2, ".program NAME LABEL [REGISTER=SYMBOL ...]")
    name = d.args[0]
    if name.text in decl.starts:
        raise err(d.loc, name.col, f"program {name.text!r} declared twice")
    presets: dict[str, str] = {}
    rest = d.args[2:]
    for i, a in enumerate(rest):
        reg, eq, sym = a.text.partition("=")
        if eq and reg and not sym and i + 1 < len(rest) and rest[i + 1].text.startswith("["):
            raise err(d.loc, a.col, f"expected REGISTER=SYMBOL, got {a.text + rest[i + 1].text!r}:"
                      " a .program presets symbols, not a real register's vector")  # (fuzz17 C5)
        if not eq or not reg or not sym:
            raise err(d.loc, a.col, f"expected REGISTER=SYMBOL, got {a.text!r}")
        if reg in presets:
            raise err(d.loc, a.col, f"register {reg!r} preset twice")
        presets[reg] = sym
    decl.starts[name.text] = (d.args[1].text, presets, d.loc, d.args)


HEAP_REGISTERS = ("hp", "hv")  # what .heap declares


def _heap(d: Directive, decl: Declarations) -> None:
    need(d, 1, ".heap SIZE", exact=True)
    size = integer(d, d.args[0])
    if decl.heap is not None:
        raise err(d.loc, d.name.col, "the heap is declared twice")
    if size < 1:
        raise err(d.loc, d.args[0].col, f"heap size must be >= 1, got {size}")
    b = decl.builder
    if taken := [r for r in HEAP_REGISTERS if r in b.spec.registers]:  # (fuzz15 F23)
        raise err(d.loc, d.name.col, f".heap declares registers hp and hv, and {taken[0]!r} "
                  "is declared already: rename that register")
    at(d, d.args[0], lambda: b.check_symbol_count(f"a heap of {size} cells", 3 * size))
    at(d, d.name, lambda: b.register("hp", [*(f"h{i}" for i in range(size)), "nil"]))
    at(d, d.name, lambda: b.register("hv"))
    decl.heap = (size, d.loc, d.args[0])


DIRECTIVES: dict[str, Callable[[Directive, Declarations], None]] = {
    ".register": _register,
    ".real": _real,
    ".codec": _codec,
    ".connection": _connection,
    ".mov": _mov,
    ".memory": _memory,
    ".stack": _stack,
    ".program": _program,
    ".heap": _heap,
}


def apply(d: Directive, decl: Declarations) -> None:
    handler = DIRECTIVES.get(d.name.text)
    if handler is None:
        raise err(d.loc, d.name.col, f"unknown directive {d.name.text!r}")
    handler(d, decl)
