"""Pass 4 of the assembler: lay statements out at program addresses.

A data tick is one address (its operations plus ``inc``); a control instruction expands into
the gate patterns of :func:`expand` (with the pads eq. 9's timing needs, see
:mod:`neurovm.asm.program`). While laying out, the layout records what the core memories
need: call sites, put literals, whether the ``rin`` firmware is used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from neurovm.asm.checks import CMP_KEY, CMP_VAL, DATA_OPS, HEAP_OPS, INPUT
from neurovm.asm.program import Instruction, SourceLoc
from neurovm.asm.syntax import Line, Stmt
from neurovm.machine import mov_name

NOT_NIL, YES_NIL = "__not_nil", "__yes_nil"


@dataclass
class Layout:
    code: list[Instruction] = field(default_factory=list)
    labels: dict[str, int] = field(default_factory=dict)
    calls: list[tuple[int, str]] = field(default_factory=list)  # (address of the call, label)
    put_lits: list[tuple[int, str, str]] = field(default_factory=list)  # (address, reg, literal)
    firmware: set[str] = field(default_factory=set)  # firmware routines the code uses
    branches: list[tuple[int, str, str]] = field(default_factory=list)  # (address, op, label)

    @property
    def here(self) -> int:
        return len(self.code)


def data_connections(s: Stmt) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The connections one data operation recalls and stores."""
    op = s.op.text
    if op == "mov":
        return (mov_name(s.args[1].text, s.args[0].text),), ()
    if op == "put":
        return (f"put_{s.args[0].text}",), ()
    if op == "in":
        return (f"{INPUT}_{s.args[0].text}",), ()
    if op in HEAP_OPS:
        return HEAP_OPS[op][:2]
    return ((s.args[0].text,), ()) if op == "recall" else ((), (s.args[0].text,))


def lay_data_tick(lay: Layout, tick: list[Stmt]) -> None:
    rec, sto = ["inc"], []
    for s in tick:
        r, st = data_connections(s)
        rec += r
        sto += st
        if s.op.text == "put":
            lay.put_lits.append((lay.here, s.args[0].text, s.args[1].text))
    lay.code.append(Instruction(tuple(rec), tuple(sto), loc=tick[0].loc, note=tick[0].op.text))


def ret_sequence(loc: SourceLoc | None, note: str) -> list[Instruction]:
    return [
        Instruction(("pop", "inc"), loc=loc, note=f"{note} 1/2"),
        Instruction(("ret",), loc=loc, note=f"{note} 2/2"),
        Instruction(("inc",), loc=loc, note="pad"),
    ]


def _pad(s: Stmt) -> Instruction:
    return Instruction(("inc",), loc=s.loc, note="pad")


def _call_jmp(lay: Layout, s: Stmt, labels) -> list[Instruction]:
    """A direct target goes through the ``call`` table (keyed by the site's pad address);
    an indirect one through ``jump_REG`` (label symbol -> address). A call also pushes and
    stores its return address, the pad (eq. 9: ipt already holds it)."""
    op, target = s.op.text, s.args[0].text
    if target in labels:
        lay.calls.append((lay.here, target))
        jump = "call"
    else:
        jump = f"jump_{target}"
    if op == "call":
        ins = Instruction((jump, "push"), ("ret",), loc=s.loc, note=f"call {target}")
    else:
        ins = Instruction((jump,), loc=s.loc, note=f"jmp {target}")
    return [ins, _pad(s)]


def _branch(lay: Layout, s: Stmt) -> list[Instruction]:
    """jeq/jne: the site's own table from the flag to the target or the fall-through."""
    lay.branches.append((lay.here, s.op.text, s.args[0].text))
    conn = f"__br{lay.here}"
    return [Instruction((conn,), loc=s.loc, note=f"{s.op.text} {s.args[0].text}"), _pad(s)]


def _cmp(lay: Layout, s: Stmt) -> list[Instruction]:
    """Equality by the network's own fast weights, five data ticks: store ``eq`` under A in
    the plastic table ``__cmt`` (every key maps to ``ne`` otherwise), recall it under B, copy
    the result to ``jmp``, and store ``ne`` under A again so the table is as it was."""
    a, b = s.args[0].text, s.args[1].text
    mov_a, mov_b, put = mov_name(a, CMP_KEY), mov_name(b, CMP_KEY), f"put_{CMP_VAL}"
    if s.literal:  # cmp A SYMBOL: the key layer gets the symbol from a put
        mov_b = f"put_{CMP_KEY}"
        lay.put_lits.append((lay.here + 1, CMP_KEY, b))
    lay.put_lits.append((lay.here, CMP_VAL, "eq"))
    lay.put_lits.append((lay.here + 3, CMP_VAL, "ne"))
    steps = [
        (("inc", mov_a, put), ()),  # key <- A; val <- eq
        (("inc", mov_b), ("__cmt",)),  # cmt[A] <- eq; key <- B
        (("inc", "__cmt", mov_a), ()),  # val <- cmt[B]; key <- A
        (("inc", mov_name(CMP_VAL, "jmp"), put), ()),  # jmp <- val; val <- ne
        (("inc",), ("__cmt",)),  # cmt[A] <- ne
    ]
    return [Instruction(r, st, loc=s.loc, note=f"cmp {a} {b} {i + 1}/5") for i, (r, st) in enumerate(steps)]


def _rin(lay: Layout, s: Stmt) -> list[Instruction]:
    lay.firmware.add("rin")
    return [
        Instruction(("rin", "push"), ("ret",), loc=s.loc, note="rin"),
        Instruction(("inc",), loc=s.loc, note="pad"),
    ]


def _push(lay: Layout, s: Stmt) -> list[Instruction]:
    r = s.args[0].text
    return [Instruction(("push", "inc"), (f"stash_{r}",), loc=s.loc, note=f"push {r}")]


def _pop(lay: Layout, s: Stmt) -> list[Instruction]:
    r = s.args[0].text
    return [
        Instruction(("pop", "inc"), loc=s.loc, note=f"pop {r} 1/2"),
        Instruction((f"stash_{r}", "inc"), loc=s.loc, note=f"pop {r} 2/2"),
    ]


EXPANSIONS: dict[str, Callable[[Layout, Stmt], list[Instruction]]] = {
    "cmp": _cmp,
    "jeq": _branch,
    "jne": _branch,
    "rin": _rin,
    "ret": lambda lay, s: ret_sequence(s.loc, "ret"),
    "push": _push,
    "pop": _pop,
    "nop": lambda lay, s: [Instruction(("inc",), loc=s.loc, note="nop")],
    "halt": lambda lay, s: [Instruction(halt=True, loc=s.loc, note="halt")],
}


def rin_firmware(lay: Layout) -> None:
    """Paper Fig. 7A lines 1–7: ``not_nil`` returns to rin's caller; ``yes_nil`` pops one
    frame more, so it returns from the routine that executed rin."""
    lay.labels[NOT_NIL] = lay.here
    lay.code.extend(ret_sequence(None, "not_nil ret"))
    lay.labels[YES_NIL] = lay.here
    lay.code.append(Instruction(("pop", "inc"), note="yes_nil pop"))
    lay.code.extend(ret_sequence(None, "yes_nil ret"))


def lay_out(lines: list[Line], labels) -> Layout:
    """Addresses of every statement; a ``halt`` after the last, then the firmware used."""
    lay = Layout()
    for ln in lines:
        if ln.label is not None:
            lay.labels[ln.label] = lay.here
        for tick in ln.ticks:
            op = tick[0].op.text
            if op in DATA_OPS:
                lay_data_tick(lay, tick)
            elif op in ("call", "jmp"):
                lay.code.extend(_call_jmp(lay, tick[0], labels))
            else:
                lay.code.extend(EXPANSIONS[tick[0].op.text](lay, tick[0]))
    lay.code.append(Instruction(halt=True, note="halt (end)"))
    if "rin" in lay.firmware:
        rin_firmware(lay)
    return lay
