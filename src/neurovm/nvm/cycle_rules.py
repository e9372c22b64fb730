"""Capacity rules for random codes that go round: a register on a cycle of the code's
recalls and movs (:func:`check_cycles`), and the registers `rin` jumps on
(:func:`check_rin_jumps`). Each warns (CapacityWarning) below the neurons per symbol at
which a held-out campaign saw the NVM part from the RVM; called by
:func:`neurovm.nvm.capacity.check_capacity`."""

from __future__ import annotations

import warnings

from neurovm.nvm.capacity import CapacityWarning
from neurovm.nvm.chain_rules import CHAIN_KINDS, recalled_names
from neurovm.nvm.flow import shortest_cycle

#: Random neurons per symbol under which a register whose patterns go round a cycle of two
#: or more registers, along movs and fixed tables the code recalls, warns (valid27 B3:
#: `mov r0 r1 | mov r1 r0` thirty times at x16 parted on 2 of 8 seeds, in a loop of 60 rounds on 5 of 6
#: at x16 and 2 of 8 at x32, a ring of 8 registers on 8 of 8 at x16, none at x64; B4: tables
#: f: a -> b and g: b -> a walked 40 rounds faulted at x16; self-recall tables are
#: :func:`chained_recalls`'s, which replays them).
CYCLE_NEURONS = 64


def check_cycles(compiled, random: set[str]) -> None:
    """A random register on a cycle of the code's movs and fixed tables (each pattern
    recalled from the last, round and round) under CYCLE_NEURONS per symbol: a warning.
    Every register on it random: a Hadamard one's orthogonal keys clean some of the
    crosstalk on the way (heap_list's hv at x16, its cycle hv -> hp -> r0 -> head -> hv
    through Hadamard ones, ran equal on 30 of 30 seeds, valid20 B2); cycles through a
    plastic table are the rewritten-table and jump rules'."""
    prog = compiled.program
    used = recalled_names(prog)
    steps: dict[str, set[str]] = {}
    for c in prog.connections:
        if (c.kind in CHAIN_KINDS and c.name in used and c.src != c.dst and not c.plastic
                and c.src in random and c.dst in random):
            steps.setdefault(c.src, set()).add(c.dst)
    for r in sorted(random):
        cd = compiled.codecs[r]
        per = cd.size / max(1, len(cd.symbols))
        if per < CYCLE_NEURONS and (cycle := shortest_cycle(steps, r)) is not None:
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: the patterns of {r!r} go round {cycle} (movs and fixed "
                f"tables the code recalls, each keyed by the last) at {per:.3g} random neurons "
                "per symbol: crosstalk compounds round such a cycle, and the NVM may part from "
                f"the RVM; give the registers on it {CYCLE_NEURONS} or more per symbol (.codec "
                f"{r} random x{CYCLE_NEURONS}) or Hadamard codes"), stacklevel=4)
            return


#: Random neurons per symbol under which `jmp`, in a program whose code has a `rin`, and
#: the registers that write it warn (valid27 B5: examples/countdown.nasm's `mov jmp num`,
#: `rin` with `jmp` or `num` at x16 dropped its gates on 1 and 2 of 16 seeds; 24 of 24 equal
#: at x32).
RIN_NEURONS = 32


def check_rin_jumps(compiled, random: set[str]) -> None:
    """`rin` recalls ipt from `jmp`: a random `jmp`, or a random register with a way into
    it (recalls and movs the code makes), under RIN_NEURONS per symbol warns."""
    prog = compiled.program
    used = recalled_names(prog)
    if "rin" not in used:
        return
    feeds = {"jmp"}
    while new := {c.src for c in prog.connections if c.kind in CHAIN_KINDS and c.name in used
                  and c.dst in feeds and c.src not in feeds}:
        feeds |= new
    for r in sorted(feeds & random):
        cd = compiled.codecs[r]
        per = cd.size / max(1, len(cd.symbols))
        if per < RIN_NEURONS:
            how = "" if r == "jmp" else ", which writes jmp,"
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: `rin` recalls ipt from jmp, and {r!r}{how} holds random "
                f"codes at {per:.3g} neurons per symbol: a return may open no gate, and the "
                f"NVM may part from the RVM; give {r!r} {RIN_NEURONS} or more per symbol "
                f"(.codec {r} random x{RIN_NEURONS}) or Hadamard codes"), stacklevel=4)
            return
