"""Pass 2 of the assembler: check every statement against the machine, and collect what the
code needs from it (mov connections, put literals, stashes).

Each instruction has one check function: it validates the operands (errors at the bad
operand's column) and returns the registers the statement writes, so a tick that writes a
register twice is caught.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from neurovm.asm.syntax import Stmt, Tok, err, unknown_instruction
from neurovm.machine import SYMBOL_RE, SYMBOL_RULE, MachineSpec, Register

#: The heap's instructions (paper Figure 2), each one recall or store of a heap connection:
#: op -> (recalled connections, stored connections, registers written).
HEAP_OPS = {
    "alloc": (("mov___hf_hp", "__hfx"), (), ("hp", "__hf")),
    "nxt": (("__hnx",), (), ("hp",)),
    "prv": (("__hpv",), (), ("hp",)),
    "mem": ((), ("__heap",), ()),
    "rem": (("__heap",), (), ("hv",)),
    "ref": ((), ("__ref",), ()),
    "drf": (("__ref",), (), ("hp",)),
}
#: Instructions that may share a tick with ``|``: each is data movement within one tick.
DATA_OPS = ("mov", "put", "recall", "store", "in", *HEAP_OPS)
MACHINE_REGISTERS = ("ipt", "spt", "gts")
#: The comparison firmware's layers: the shared key layer and the result.
CMP_KEY, CMP_VAL = "__cmk", "__cmv"
INPUT = "__in"


@dataclass
class Needs:
    """What the program's statements ask of the machine (filled while checking)."""

    spec: MachineSpec
    labels: set[str]
    mov_ok: set[tuple[str, str]]
    symbols_anywhere: set[str]  # every declared symbol of every register
    movs_used: set[tuple[str, str]] = field(default_factory=set)  # (src, dst)
    puts: dict[str, set[str]] = field(default_factory=dict)  # register -> literals
    stashes: set[str] = field(default_factory=set)
    recalled: set[str] = field(default_factory=set)  # user connections recalled somewhere
    tick_conns: set[str] = field(default_factory=set)  # connections used in the current tick
    # registers of indirect jumps and calls -> (statement, token) of the first such site
    jumps_via: dict[str, tuple[Stmt, Tok]] = field(default_factory=dict)
    compared: dict[str, None] = field(default_factory=dict)  # registers cmp reads, in order
    compared_literals: dict[str, None] = field(default_factory=dict)  # symbols cmp compares with
    flag_loc: Stmt | None = None  # the first cmp/jeq/jne: they need eq and ne in jmp
    reads_flag: bool = False  # a jeq, jne or rin: ipt is recalled from jmp's codes
    inputs: dict[str, None] = field(default_factory=dict)  # registers `in` writes
    heap: bool = False  # a .heap was declared


def reg(n: Needs, tok: Tok, s: Stmt, symbolic: bool = True) -> Register:
    if tok.text in MACHINE_REGISTERS:
        raise err(s.loc, tok.col, f"register {tok.text!r} is the machine's own; programs cannot use it here")
    r = n.spec.registers.get(tok.text)
    if r is None:
        raise err(s.loc, tok.col, f"unknown register {tok.text!r}")
    if symbolic and r.real:
        raise err(s.loc, tok.col, f"register {tok.text!r} is real-valued; '{s.op.text}' needs a symbolic register")
    return r


def arity(s: Stmt, k: int, usage: str) -> None:
    if len(s.args) != k:
        col = s.args[k].col if len(s.args) > k else s.op.col
        raise err(s.loc, col, f"usage: {usage}")


def label(n: Needs, s: Stmt, tok: Tok, what: str = "routine") -> str:
    if tok.text not in n.labels:
        raise err(s.loc, tok.col, f"unknown {what} {tok.text!r}")
    return tok.text


def _mov(n: Needs, s: Stmt) -> list[str]:
    arity(s, 2, "mov DST SRC")
    dst, lit = reg(n, s.args[0], s), s.args[1].text
    if lit not in n.spec.registers and lit not in MACHINE_REGISTERS and (
            lit in (dst.symbols or ()) or lit in n.symbols_anywhere or lit in n.labels):
        # (old35 O2: the 2019 NVM's `mov r0 A` of a symbol was "unknown register 'A'")
        raise err(s.loc, s.args[1].col, f"{lit!r} is a symbol, not a register: `mov` copies"
                  f" a register; write the symbol with `put {dst.name} {lit}`")
    src = reg(n, s.args[1], s)
    if dst.name == src.name:
        raise err(s.loc, s.args[1].col, "mov from a register to itself")
    if (src.name, dst.name) not in n.mov_ok:
        raise err(s.loc, s.op.col,
                  f"no mov connection from {src.name!r} to {dst.name!r}; declare both in a .mov group")
    n.movs_used.add((src.name, dst.name))
    return [dst.name]


def _put(n: Needs, s: Stmt) -> list[str]:
    arity(s, 2, "put DST SYMBOL")
    dst = reg(n, s.args[0], s)
    lit = s.args[1].text
    if not SYMBOL_RE.match(lit):
        raise err(s.loc, s.args[1].col, f"bad literal {lit!r} ({SYMBOL_RULE})")
    if dst.symbols is not None and lit not in dst.symbols:
        raise err(s.loc, s.args[1].col, f"literal {lit!r} is not a symbol of register {dst.name!r}")
    if dst.symbols is None and lit not in n.symbols_anywhere and lit not in n.labels \
            and not (dst.name == "jmp" and lit in ("eq", "ne", "nil")):  # (cmp's own: valid16 B1)
        raise err(s.loc, s.args[1].col,
                  f"literal {lit!r} is not a symbol of any register; declare it in a .register")
    n.puts.setdefault(dst.name, set()).add(lit)
    return [dst.name]


def _recall_store(n: Needs, s: Stmt) -> list[str]:
    op = s.op.text
    arity(s, 1, f"{op} CONNECTION")
    name = s.args[0].text
    c = n.spec.connections.get(name)
    if c is None:
        raise err(s.loc, s.args[0].col, f"unknown connection {name!r}")
    if name in n.tick_conns:
        raise err(s.loc, s.args[0].col, f"connection {name!r} used twice in one tick")
    n.tick_conns.add(name)
    if op == "store":
        if not c.plastic:
            raise err(s.loc, s.args[0].col,
                      f"connection {name!r} is not plastic; declare it 'plastic' to store into it")
        return []
    if c.dst == "ipt":  # every data tick already recalls `inc` into ipt
        raise err(s.loc, s.args[0].col,
                  f"connection {name!r} writes 'ipt', which every data tick increments; programs cannot recall into it")
    n.recalled.add(name)
    return [c.dst]


def _call_jmp(n: Needs, s: Stmt) -> list[str]:
    """``call/jmp LABEL`` or, through a register holding a label, ``call/jmp REG``."""
    op = s.op.text
    arity(s, 1, f"{op} LABEL|REGISTER")
    tok = s.args[0]
    is_label, is_reg = tok.text in n.labels, tok.text in n.spec.registers
    if is_label and is_reg:
        raise err(s.loc, tok.col, f"{tok.text!r} is both a label and a register; rename one")
    if is_label:
        return []
    if not is_reg and tok.text not in MACHINE_REGISTERS:
        raise err(s.loc, tok.col, f"unknown {'routine' if op == 'call' else 'label'} {tok.text!r}"
                  " (neither a label nor a register)")
    n.jumps_via.setdefault(reg(n, tok, s).name, (s, tok))
    return []


def jump_registers_hold_labels(n: Needs) -> None:
    """After the registers' symbols are known: a register that ``call REG``/``jmp REG``
    reads must hold some label, else every jump through it faults."""
    for name, (s, tok) in n.jumps_via.items():
        syms = n.spec.registers[name].symbols or ()
        if not any(x in n.labels for x in syms):
            shown = ", ".join(syms[:6]) + (", ..." if len(syms) > 6 else "")
            raise err(s.loc, tok.col, f"register {name!r} holds no label (its symbols: {shown}), "
                      f"so '{s.op.text} {name}' could only fault; put a label's name in it")


def _cmp(n: Needs, s: Stmt) -> list[str]:
    """``cmp A B``: B a register, or a symbol (a literal) when no register has that name."""
    arity(s, 2, "cmp REGISTER REGISTER|SYMBOL")
    a, b = s.args
    ra = reg(n, a, s)
    n.compared[ra.name] = None
    if b.text in n.spec.registers or b.text in MACHINE_REGISTERS:
        n.compared[reg(n, b, s).name] = None
    else:
        if not SYMBOL_RE.match(b.text):
            raise err(s.loc, b.col, f"bad literal {b.text!r} ({SYMBOL_RULE})")
        if ra.symbols is not None and b.text not in ra.symbols:
            raise err(s.loc, b.col, f"{b.text!r} is neither a register nor a symbol of register"
                      f" {ra.name!r}: the comparison could never be equal")
        flag = ra.name == "jmp" and b.text in ("eq", "ne", "nil")  # what cmp and rin put there
        if ra.symbols is None and b.text not in n.symbols_anywhere and b.text not in n.labels \
                and not flag:
            raise err(s.loc, b.col, f"{b.text!r} is neither a register nor a symbol of any register;"
                      " declare it in a .register")
        n.compared_literals[b.text] = None
        n.puts.setdefault(CMP_KEY, set()).add(b.text)
        s.literal = True
    n.flag_loc = n.flag_loc or s
    return ["jmp"]


def _branch(n: Needs, s: Stmt) -> list[str]:
    arity(s, 1, f"{s.op.text} LABEL")
    label(n, s, s.args[0], "label")
    n.flag_loc = n.flag_loc or s
    n.reads_flag = True
    return []


def _rin(n: Needs, s: Stmt) -> list[str]:
    arity(s, 0, "rin")
    n.reads_flag = True
    return []


def _in(n: Needs, s: Stmt) -> list[str]:
    arity(s, 1, "in REGISTER")
    r = reg(n, s.args[0], s)
    n.inputs[r.name] = None
    if INPUT in n.tick_conns:  # the input layer holds one symbol at a time
        raise err(s.loc, s.op.col, "only one 'in' per tick: the environment writes one symbol")
    n.tick_conns.add(INPUT)
    return [r.name]


def _heap_op(n: Needs, s: Stmt) -> list[str]:
    arity(s, 0, s.op.text)
    if not n.heap:
        raise err(s.loc, s.op.col, f"'{s.op.text}' needs a heap; declare one with .heap SIZE")
    recalls, stores, writes = HEAP_OPS[s.op.text]
    n.recalled.update(c for c in recalls if c in ("__heap", "__ref"))  # (the value's ways)
    for c in (*recalls, *stores):
        if c in n.tick_conns:
            raise err(s.loc, s.op.col, f"'{s.op.text}' uses heap connection {c!r} a second time in this tick")
        n.tick_conns.add(c)
    return list(writes)


def _no_operands(n: Needs, s: Stmt) -> list[str]:
    arity(s, 0, s.op.text)
    return []


def _push_pop(n: Needs, s: Stmt) -> list[str]:
    arity(s, 1, f"{s.op.text} REGISTER")
    r = reg(n, s.args[0], s)
    n.stashes.add(r.name)
    return [r.name] if s.op.text == "pop" else []


CHECKS: dict[str, Callable[[Needs, Stmt], list[str]]] = {
    "mov": _mov,
    "put": _put,
    "recall": _recall_store,
    "store": _recall_store,
    "call": _call_jmp,
    "jmp": _call_jmp,
    "cmp": _cmp,
    "jeq": _branch,
    "jne": _branch,
    "in": _in,
    **{op: _heap_op for op in HEAP_OPS},
    "ret": _no_operands,
    "rin": _rin,
    "nop": _no_operands,
    "halt": _no_operands,
    "push": _push_pop,
    "pop": _push_pop,
}


def check_tick(n: Needs, tick: list[Stmt]) -> None:
    """Check the statements of one tick: known instructions, only data operations combined,
    no register written twice."""
    if len(tick) > 1:
        for s in tick:
            if s.op.text not in DATA_OPS:
                raise err(s.loc, s.op.col,
                          f"'{s.op.text}' cannot share a tick; only {', '.join(DATA_OPS)} can be"
                          " combined with '|'")
    n.tick_conns = set()
    writes: set[str] = set()
    for s in tick:
        check = CHECKS.get(s.op.text)
        if check is None:
            raise err(s.loc, s.op.col, unknown_instruction(s.op.text))
        for w in check(n, s):
            if w in writes:
                raise err(s.loc, s.op.col, f"register {w!r} is written twice in one tick")
            writes.add(w)
