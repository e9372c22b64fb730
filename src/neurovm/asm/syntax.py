"""Pass 1 of the assembler: source lines -> labels, statements and directives.

A line is ``[LABEL:] [STATEMENT [| STATEMENT ...]]``, or a directive ``.NAME ARG ...``;
``;`` or ``#`` starts a comment. Statements joined by ``|`` share one tick.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from itertools import chain

from neurovm.asm.program import SourceLoc
from neurovm.errors import NeurovmError, show_path

TOKEN_RE = re.compile(r"\[[^\]]*\]?|\||[^ \t|\[]+")  # (tokens part at ASCII spaces and tabs)
# a Unicode space (U+00A0, U+3000, ...), a form feed or a vertical tab (fuzz26 A9: FF/VT split)
OTHER_SPACE_RE = re.compile(r"[^\S \t]")
SPACE_NAMES = {"\f": "FORM FEED", "\v": "VERTICAL TAB"}  # (unicodedata names no controls)
#: Invisible format characters (a zero-width space or joiner, a soft hyphen, a byte-order mark
#: past the first character, a direction mark): no space to Python, so they stuck to a token
#: and the message showed a name that looked right (asm31 A2)
INVISIBLE_RE = re.compile("[\u00ad\u061c\u180e\u200b-\u200f\u202a-\u202e\u2060-\u2064"
                          "\u2066-\u206f\ufeff]")
COMMENT_RE = re.compile(r"[;#]")
#: A label: an identifier, with dots allowed after its first character (`stl.not`, as in the
#: 2019 NVM's standard library). Labels are symbols of `ipt` and of jump registers.
LABEL_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]*$")
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")  # (a register's name, as a hint may show it)
#: Labels and names the machine keeps for its own firmware and layers.
RESERVED_PREFIX = "__"


#: Operands of every instruction and its usage line (the checks of :mod:`~neurovm.asm.checks`
#: say the same): a statement is checked against it as its tokens are read (prog34 X2)
ARITY: dict[str, tuple[int, str]] = {
    "mov": (2, "mov DST SRC"), "put": (2, "put DST SYMBOL"),
    "recall": (1, "recall CONNECTION"), "store": (1, "store CONNECTION"),
    "call": (1, "call LABEL|REGISTER"), "jmp": (1, "jmp LABEL|REGISTER"),
    "cmp": (2, "cmp REGISTER REGISTER|SYMBOL"), "jeq": (1, "jeq LABEL"), "jne": (1, "jne LABEL"),
    "in": (1, "in REGISTER"), "push": (1, "push REGISTER"), "pop": (1, "pop REGISTER"),
    **{op: (0, op) for op in ("alloc", "nxt", "prv", "mem", "rem", "ref", "drf",
                              "ret", "rin", "nop", "halt")},
}


#: The 2019 NVM's instructions (Katz et al.'s `nvm`) that neurovm names otherwise, and what to
#: write instead (old35 O1: each was a bare "unknown instruction 'sub'")
OLD_NVM = {
    "sub": "a call is `call LABEL|REGISTER`", "subv": "a call is `call LABEL`",
    "subd": "a call through a register is `call REGISTER`", "jie": "use `jeq LABEL`",
    "exit": "use `halt`", "movv": "a literal is `put DST SYMBOL`",
    "movd": "a copy is `mov DST SRC`", "jmpv": "use `jmp LABEL`", "jmpd": "use `jmp REGISTER`",
    "cmpv": "use `cmp REGISTER SYMBOL`", "cmpd": "use `cmp REGISTER REGISTER`",
    **dict.fromkeys(("mref", "mdrf"), "neurovm has no pointer to a pointer: keep addresses in"
                    " a plastic table keyed by hp (`.connection link hp q plastic`, `store"
                    " link`, `recall link`)"),
}


#: The 2019 NVM's heap instructions took the register they move (`mem r0`); here they move
#: ``hv`` (old35 O2: `mem r0` was a bare "usage: mem"): what each does and the two lines
HEAP_WITH_REGISTER = {
    "mem": ("writes hv into the cell at hp", "mov hv {r}`, then `mem"),
    "rem": ("reads the cell at hp into hv", "rem`, then `mov {r} hv"),
    "ref": ("files hp under the symbol in hv", "mov hv {r}`, then `ref"),
    "drf": ("restores hp from the symbol in hv", "mov hv {r}`, then `drf"),
}


def too_many_operands(op: str, usage: str, extra: str, first: bool) -> str:
    """The usage message for an operand too many (``extra``, the first one past ``usage``'s)."""
    how = HEAP_WITH_REGISTER.get(op) if first and NAME_RE.match(extra) else None
    if how is None:
        return f"usage: {usage}"
    return (f"usage: {op} (it takes no operand: it {how[0]}; for the 2019 NVM's "
            f"`{op} {extra}` write `" + how[1].format(r=extra) + "`)")


def unknown_instruction(op: str) -> str:
    """The message for an instruction neurovm does not have (naming neurovm's own where it is
    one of the 2019 NVM's; README "The 2019 NVM's tests, re-expressed")."""
    hint = OLD_NVM.get(op)
    return f"unknown instruction {op!r}" + (
        f" (the 2019 NVM's '{op}'; {hint})" if hint else "")


@dataclass(slots=True)
class Tok:
    text: str
    col: int  # 1-based


@dataclass
class Stmt:
    op: Tok
    args: list[Tok]
    loc: SourceLoc
    #: set by the checks: the last operand is a literal symbol, not a register (`cmp r0 A`)
    literal: bool = False


@dataclass
class Line:
    label: str | None
    label_loc: SourceLoc | None
    ticks: list[list[Stmt]] = field(default_factory=list)  # [] or [stmts of one tick]


@dataclass
class Directive:
    name: Tok
    args: list[Tok]
    loc: SourceLoc


def err(loc: SourceLoc, col: int | None, msg: str) -> NeurovmError:
    return NeurovmError(f"{show_path(loc.file)}:{loc.line}:{col or loc.col}: {msg}")


LINE_END_RE = re.compile(r"\r\n|\r|\n")


def tokenize(text: str, filename: str):
    """Yield ``(tokens, loc)`` for every line with code, in order."""
    # lines end at \n, \r\n or \r only (as editors count them): str.splitlines would also
    # end one at a form feed, U+2028 and the like, and run a comment's rest as code
    # a byte-order mark, as assemble_file drops it (asm31 A2: `Path.read_text()` of such a
    text = text.removeprefix("\ufeff")  # file was "unknown instruction '\ufeff.register'")
    for lineno, raw in enumerate(LINE_END_RE.split(text), start=1):
        code = COMMENT_RE.split(raw, maxsplit=1)[0]
        if not code.strip(" \t\f\v"):  # (a line of blanks only: a form feed as a page
            code = ""  # break, as in old sources, fuzz27 D5)
        if odd := INVISIBLE_RE.search(code):
            c = odd.group(0)
            raise err(SourceLoc(filename, lineno, odd.start() + 1, raw), odd.start() + 1,
                      f"U+{ord(c):04X} {unicodedata.name(c, 'an invisible character')} in code:"
                      " an invisible character; delete it")
        if odd := OTHER_SPACE_RE.search(code):  # (fuzz21 C3: U+00A0 split `r x` unseen)
            c = odd.group(0)
            name = SPACE_NAMES.get(c) or unicodedata.name(c, "a space")
            raise err(SourceLoc(filename, lineno, odd.start() + 1, raw), odd.start() + 1,
                      f"U+{ord(c):04X} {name} in code: separate "
                      "tokens with ASCII spaces or tabs")
        # the tokens one by one (prog34 X2: a 60 MB line of `nop nop ...` was made into 15
        # million tokens, 3.3 GB and 28 s, before its second token's "usage: nop")
        found = TOKEN_RE.finditer(code)
        first = next(found, None)
        if first is not None:
            toks = chain((Tok(first.group(0), first.start() + 1),),
                         (Tok(m.group(0), m.start() + 1) for m in found))
            yield toks, SourceLoc(filename, lineno, first.start() + 1, raw)


def parse_line(tokens: Iterable[Tok], loc: SourceLoc) -> Line | Directive:
    """One line's label and statements, or its directive."""
    it = iter(tokens)
    first = next(it)
    if first.text.startswith("."):
        return Directive(first, list(it), loc)
    label = label_loc = None
    if first.text.endswith(":"):
        label, label_loc = first.text[:-1], loc
        if not LABEL_RE.match(label):
            raise err(loc, first.col, f"bad label name {label!r}")
        if label.startswith(RESERVED_PREFIX):
            raise err(loc, first.col, f"label {label!r} is reserved for the machine's firmware"
                      f" (names starting with {RESERVED_PREFIX!r})")
        head = next(it, None)
    else:
        head, second = first, next(it, None)
        if second is not None and second.text == ":":
            raise err(loc, second.col, "no space allowed before ':' of a label")
        if second is not None:
            it = chain((second,), it)
    line = Line(label, label_loc)
    if head is not None and head.text.startswith("."):  # (asm31 A4: "unknown instruction '.stack'")
        raise err(loc, head.col, f"directive {head.text!r} after a label: a directive"
                  " stands on a line of its own")
    if head is not None:
        line.ticks.append(statements(chain((head,), it), loc))
    return line


def statements(tokens: Iterable[Tok], loc: SourceLoc) -> list[Stmt]:
    """The statements of one tick, split at ``|``, each checked for its instruction, its
    number of operands and whether it may share a tick as its tokens come (prog34 X2: the
    first line's error waited for every line of the file, 77 s and 4.3 GB for 61 MB)."""
    stmts: list[Stmt] = []
    last: Tok | None = None
    for t in _statement_tokens(tokens, loc, stmts):
        last = t
    if last is None or not stmts or last.text == "|":
        raise err(loc, last.col if last else loc.col, "empty statement around '|'")
    _complete(stmts[-1])
    return stmts


def _statement_tokens(tokens: Iterable[Tok], loc: SourceLoc, stmts: list[Stmt]) -> Iterator[Tok]:
    """Fill ``stmts`` from ``tokens`` (yielding each one as it is read), raising a statement's
    syntax error at the token where it shows."""
    from neurovm.asm.checks import DATA_OPS

    new = True  # the next token begins a statement
    for t in tokens:
        yield t
        if t.text == "|":
            if new:  # (asm31 A3: the column was the line's last token's)
                raise err(loc, t.col, "empty statement around '|'")
            _complete(stmts[-1])
            if len(stmts) == 1 and stmts[0].op.text not in DATA_OPS:
                raise _cannot_share(stmts[0])
            new = True
        elif new:
            s = Stmt(t, [], SourceLoc(loc.file, loc.line, t.col, loc.text))
            if t.text not in ARITY:
                raise err(s.loc, t.col, unknown_instruction(t.text))
            if stmts and t.text not in DATA_OPS:
                raise _cannot_share(s)
            stmts.append(s)
            new = False
        else:
            s = stmts[-1]
            k, usage = ARITY[s.op.text]
            if len(s.args) == k:  # (the column of the first operand too many)
                raise err(s.loc, t.col, too_many_operands(s.op.text, usage, t.text, k == 0))
            s.args.append(t)


def _complete(s: Stmt) -> None:
    k, usage = ARITY[s.op.text]
    if len(s.args) < k:
        raise err(s.loc, s.op.col, f"usage: {usage}")


def _cannot_share(s: Stmt) -> Exception:
    from neurovm.asm.checks import DATA_OPS

    return err(s.loc, s.op.col, f"'{s.op.text}' cannot share a tick; only "
               f"{', '.join(DATA_OPS)} can be combined with '|'")
