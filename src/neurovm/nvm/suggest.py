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


def working_factor(compiled, layer: str | tuple[str, ...], passes) -> int | None:
    """The first factor F of FACTORS above the layer's own neurons per symbol (of each of
    several layers) at which the program compiled again with ``.codec LAYER random xF`` (the
    same seed; the program's own memories) makes ``passes(rebuilt)`` true; None where none
    does up to MAX_NEURONS."""
    from neurovm.nvm.compile import _compile

    prog = compiled.program
    layers = (layer,) if isinstance(layer, str) else tuple(layer)
    count = {name: len(compiled.codecs[name].symbols) for name in layers}
    for factor in FACTORS:
        if all(factor * count[n] <= compiled.codecs[n].size for n in layers):
            continue
        if any(factor * count[n] > MAX_NEURONS for n in layers):
            return None
        regs = tuple(replace(r, size=max(factor * count[r.name], compiled.codecs[r.name].size))
                     if r.name in count else r for r in prog.registers)
        try:
            if passes(_compile(replace(prog, registers=regs), compiled.seed, None)):
                return factor
        except (NeurovmError, ValueError, RuntimeError, MemoryError):  # (a hint is no
            return None  # reason to fail the compile it explains)
    return None


def more_neurons(compiled, layer: str | tuple[str, ...], passes, what: str) -> str:
    """The hint that ends a message: the working size where one is found (``what`` says
    what holds there), else the form."""
    factor = working_factor(compiled, layer, passes)
    if factor is None:
        return " (.codec REGISTER random SIZE|xFACTOR)"
    return _named((layer,) if isinstance(layer, str) else layer, factor, what, compiled.seed)


def _named(layers, factor: int, what: str, seed: int) -> str:
    """`` (.codec A random xF, .codec B random xF: WHAT there, on seed S)``."""
    names = ", ".join(f".codec {n} random x{factor}" for n in layers)
    return f" ({names}: {what} there, on seed {seed})"


def compare_hint(compiled, site: str, min_margin: float, drifted: bool) -> str:
    """The hint of a `cmp` whose answer is thin or wrong with random codes: the size of its
    random sides at which every comparison clears ``min_margin`` (prog33 X3: it said "16 or
    more per symbol" to registers already at 16), else the form."""
    from neurovm.nvm.capacity import drifted_patterns
    from neurovm.nvm.compare_check import compare_margin

    def passes(c2) -> bool:
        found = compare_margin(c2, drifted_patterns(c2) if drifted else None)
        return found is None or found[0] >= min_margin

    sides = tuple(r for r in dict.fromkeys(site.split()[1:])
                  if r in compiled.codecs and compiled.codecs[r].kind == "random")
    factor = working_factor(compiled, sides, passes) if sides else None
    if factor is not None:
        return _named(sides, factor, f"every `cmp` answers with a margin of {min_margin} or "
                      "more", compiled.seed)
    per = min((compiled.codecs[r].size / len(compiled.codecs[r].symbols) for r in sides),
              default=0.0)
    least = "16 or more" if per < 16 else f"more than {per:.3g}"
    return f" (.codec REGISTER random SIZE|xFACTOR, {least} per symbol)"


def same_codes(codec) -> tuple[int, int] | None:
    """The first two symbols of a codec drawn the same pattern (indices), or None."""
    p = codec.patterns
    same = np.argwhere(np.triu(p @ p.T >= codec.size, 1)) if len(p) > 1 else ()
    return None if len(same) == 0 else (int(same[0][0]), int(same[0][1]))
