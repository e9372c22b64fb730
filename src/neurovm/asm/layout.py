"""Pass 4 of the assembler: lay statements out at program addresses.

A data tick is one address (its operations plus ``inc``); a control instruction expands into
the gate patterns of :func:`expand` (with the pads eq. 9's timing needs, see
:mod:`neurovm.asm.program`). While laying out, the layout records what the core memories
need: call sites, put literals, whether the ``rin`` firmware is used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from neurovm.asm.checks import DATA_OPS
from neurovm.asm.program import Instruction, SourceLoc
from neurovm.asm.syntax import Line, Stmt

NOT_NIL, YES_NIL = "__not_nil", "__yes_nil"


@dataclass
class Layout:
    code: list[Instruction] = field(default_factory=list)
    labels: dict[str, int] = field(default_factory=dict)
    calls: list[tuple[int, str]] = field(default_factory=list)  # (address of the call, label)
    put_lits: list[tuple[int, str, str]] = field(default_factory=list)  # (address, reg, literal)
    firmware: set[str] = field(default_factory=set)  # firmware routines the code uses

    @property
    def here(self) -> int:
        return len(self.code)


def data_connection(s: Stmt) -> str:
    op = s.op.text
    if op == "mov":
        return f"mov_{s.args[1].text}_{s.args[0].text}"
    if op == "put":
        return f"put_{s.args[0].text}"
    return s.args[0].text


def lay_data_tick(lay: Layout, tick: list[Stmt]) -> None:
    rec, sto = ["inc"], []
    for s in tick:
        (sto if s.op.text == "store" else rec).append(data_connection(s))
        if s.op.text == "put":
            lay.put_lits.append((lay.here, s.args[0].text, s.args[1].text))
    lay.code.append(Instruction(tuple(rec), tuple(sto), loc=tick[0].loc, note=tick[0].op.text))


def ret_sequence(loc: SourceLoc | None, note: str) -> list[Instruction]:
    return [
        Instruction(("pop", "inc"), loc=loc, note=f"{note} 1/2"),
        Instruction(("ret",), loc=loc, note=f"{note} 2/2"),
        Instruction(("inc",), loc=loc, note="pad"),
    ]


def _call(lay: Layout, s: Stmt) -> list[Instruction]:
    lay.calls.append((lay.here, s.args[0].text))
    return [
        Instruction(("call", "push"), ("ret",), loc=s.loc, note=f"call {s.args[0].text}"),
        Instruction(("inc",), loc=s.loc, note="pad"),
    ]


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
    "call": _call,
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


def lay_out(lines: list[Line]) -> Layout:
    """Addresses of every statement; a ``halt`` after the last, then the firmware used."""
    lay = Layout()
    for ln in lines:
        if ln.label is not None:
            lay.labels[ln.label] = lay.here
        for tick in ln.ticks:
            if tick[0].op.text in DATA_OPS:
                lay_data_tick(lay, tick)
            else:
                lay.code.extend(EXPANSIONS[tick[0].op.text](lay, tick[0]))
    lay.code.append(Instruction(halt=True, note="halt (end)"))
    if "rin" in lay.firmware:
        rin_firmware(lay)
    return lay
