"""A size that works, for the capacity messages of a random layer that said only "give it
more neurons (.codec REGISTER random SIZE|xFACTOR)" (prog33 X3): the program is built again
(codecs and W(0), no capacity checks) with the layer at 16, 32, 64 and 128 neurons per
symbol, the same seed, and the first size at which the failed check passes is named."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from neurovm.errors import NeurovmError

#: Neurons per symbol tried, in order (those at or under the layer's own are skipped).
FACTORS = (16, 32, 64, 128)
#: No layer larger than this is built for a hint (a rebuild of a larger one costs seconds).
MAX_NEURONS = 8192


def working_factor(compiled, layer: str, passes) -> int | None:
    """The first factor F of FACTORS above ``layer``'s own neurons per symbol at which the
    program compiled again with ``.codec LAYER random xF`` (the same seed; the program's own
    memories) makes ``passes(rebuilt)`` true; None where none does up to MAX_NEURONS."""
    from neurovm.nvm.compile import _compile

    prog = compiled.program
    codec = compiled.codecs[layer]
    count = len(codec.symbols)
    for factor in FACTORS:
        if factor * count <= codec.size or factor * count > MAX_NEURONS:
            continue
        regs = tuple(replace(r, size=factor * count) if r.name == layer else r
                     for r in prog.registers)
        try:
            if passes(_compile(replace(prog, registers=regs), compiled.seed, None)):
                return factor
        except (NeurovmError, ValueError, RuntimeError, MemoryError):  # (a hint is no
            return None  # reason to fail the compile it explains)
    return None


def more_neurons(compiled, layer: str, passes, what: str) -> str:
    """The hint that ends a message: the working size where one is found (``what`` says
    what holds there), else the form."""
    factor = working_factor(compiled, layer, passes)
    if factor is None:
        return " (.codec REGISTER random SIZE|xFACTOR)"
    return f" (.codec {layer} random x{factor}: {what} there, on seed {compiled.seed})"


def same_codes(codec) -> tuple[int, int] | None:
    """The first two symbols of a codec drawn the same pattern (indices), or None."""
    p = codec.patterns
    same = np.argwhere(np.triu(p @ p.T >= codec.size, 1)) if len(p) > 1 else ()
    return None if len(same) == 0 else (int(same[0][0]), int(same[0][1]))
