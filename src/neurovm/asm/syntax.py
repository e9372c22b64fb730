"""Pass 1 of the assembler: source lines -> labels, statements and directives.

A line is ``[LABEL:] [STATEMENT [| STATEMENT ...]]``, or a directive ``.NAME ARG ...``;
``;`` or ``#`` starts a comment. Statements joined by ``|`` share one tick.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass, field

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
#: Labels and names the machine keeps for its own firmware and layers.
RESERVED_PREFIX = "__"


@dataclass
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
        toks = [Tok(m.group(0), m.start() + 1) for m in TOKEN_RE.finditer(code)]
        if toks:
            yield toks, SourceLoc(filename, lineno, toks[0].col, raw)


def parse_line(toks: list[Tok], loc: SourceLoc) -> Line | Directive:
    """One line's label and statements, or its directive."""
    if toks[0].text.startswith("."):
        return Directive(toks[0], toks[1:], loc)
    label = label_loc = None
    if toks[0].text.endswith(":"):
        label, label_loc = toks[0].text[:-1], loc
        if not LABEL_RE.match(label):
            raise err(loc, toks[0].col, f"bad label name {label!r}")
        if label.startswith(RESERVED_PREFIX):
            raise err(loc, toks[0].col, f"label {label!r} is reserved for the machine's firmware"
                      f" (names starting with {RESERVED_PREFIX!r})")
        toks = toks[1:]
    elif len(toks) > 1 and toks[1].text == ":":
        raise err(loc, toks[1].col, "no space allowed before ':' of a label")
    line = Line(label, label_loc)
    if toks and toks[0].text.startswith("."):  # (asm31 A4: "unknown instruction '.stack'")
        raise err(loc, toks[0].col, f"directive {toks[0].text!r} after a label: a directive"
                  " stands on a line of its own")
    if toks:
        line.ticks.append(statements(toks, loc))
    return line


def statements(toks: list[Tok], loc: SourceLoc) -> list[Stmt]:
    """The statements of one tick, split at ``|``."""
    groups: list[list[Tok]] = [[]]
    for t in toks:
        if t.text == "|":
            if not groups[-1]:  # (asm31 A3: the column was the line's last token's)
                raise err(loc, t.col, "empty statement around '|'")
            groups.append([])
        else:
            groups[-1].append(t)
    if not groups[-1]:
        raise err(loc, toks[-1].col, "empty statement around '|'")
    stmts = []
    for g in groups:
        stmts.append(Stmt(g[0], g[1:], SourceLoc(loc.file, loc.line, g[0].col, loc.text)))
    return stmts
