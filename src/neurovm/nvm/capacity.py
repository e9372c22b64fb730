"""Is a layer big enough? Decoding margins of compiled memories, and a capacity warning.

With Hadamard codes every stored association is recalled exactly (margin 1). Random ±1
codes (Katz et al. 2019) are only nearly orthogonal: each recall carries crosstalk from
the other keys of the connection, about ``sqrt(K / N)`` for K stored keys in N neurons, so
margins shrink as a layer fills up. Below :data:`MIN_MARGIN` a recall is close to naming
the wrong symbol (or none), and the network can part from the RVM: compile_program warns.
At a margin of 0 or less a clean key already recalls the wrong symbol (or none): the network
does not hold its own program, and compile_program refuses it (:class:`CapacityError`, a
user error: the codec is too small) unless asked only to warn.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

from neurovm.errors import NeurovmError
from neurovm.nvm.learning import sigma

#: Smallest decoding margin (best minus second similarity) accepted without a warning.
MIN_MARGIN = 0.5


class CapacityWarning(UserWarning):
    """A layer is too small for its codes: recalls come back with thin decoding margins."""


class CapacityError(NeurovmError):
    """A layer is too small for its codes: a stored association recalls the wrong symbol."""


def pattern_crosstalk(codec) -> float:
    """Largest |similarity| between two distinct patterns of a codec (0 for Hadamard)."""
    p = codec.patterns
    if len(p) < 2:
        return 0.0
    g = np.abs(p @ p.T) / codec.size
    np.fill_diagonal(g, 0.0)
    return float(g.max())


def recall_margins(compiled, connection: str) -> tuple[float, str | None]:
    """The smallest decoding margin over the stored keys of ``connection`` (recalled from
    W(0) as the network would, through sigma), and the key it belongs to; ``(1.0, None)``
    for a connection with nothing to check (no keys, or a real-valued destination)."""
    prog = compiled.program
    c = prog.connection(connection)
    pairs = prog.memories.get(connection, {})
    if not pairs or prog.register(c.dst).real:
        return 1.0, None
    keys, vals = compiled.codecs[c.src], compiled.codecs[c.dst]
    names = list(pairs)
    x = torch.from_numpy(keys.patterns[[keys.index[k] for k in names]])  # [K, N_src]
    acts = sigma(x @ compiled.weights[connection].T).numpy()  # [K, N_dst]
    sims = vals.similarities(acts)  # [K, S_dst]
    want = np.array([vals.index[pairs[k]] for k in names])
    right = sims[np.arange(len(names)), want]
    sims[np.arange(len(names)), want] = -np.inf
    margin = right - sims.max(1) if sims.shape[1] > 1 else right + 1.0
    i = int(np.argmin(margin))
    return float(margin[i]), names[i]


def check_capacity(compiled, min_margin: float = MIN_MARGIN, strict: bool = True) -> dict[str, float]:
    """Margins of every connection touching a random codec; warns (CapacityWarning) for
    each one under ``min_margin``, naming the layer to enlarge, and raises CapacityError for
    the first one at 0 or below (``strict=False``: warns for those too). Returns connection
    -> smallest margin."""
    prog = compiled.program
    random = {n for n, cd in compiled.codecs.items() if cd.kind == "random"}
    out: dict[str, float] = {}
    for c in prog.connections:
        if c.src not in random and c.dst not in random:
            continue
        margin, key = recall_margins(compiled, c.name)
        out[c.name] = margin
        if margin < min_margin:
            layer = c.src if c.src in random else c.dst
            cd = compiled.codecs[layer]
            broken = margin <= 0
            text = (f"{prog.source_file}: layer {layer!r} ({cd.size} random neurons,"
                    f" {len(cd.symbols)} symbols) is too small: connection {c.name!r} recalls"
                    f" key {key!r} with decoding margin {margin:.2f}"
                    + (" (a wrong symbol or none)" if broken else f" (< {min_margin})")
                    + "; give it more neurons (.codec REGISTER random SIZE|xFACTOR)")
            if broken and strict:
                raise CapacityError(text)
            warnings.warn(CapacityWarning(text), stacklevel=3)
    return out
