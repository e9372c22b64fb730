"""Does ``cmp`` still answer right with random codes? A check of every comparison site.

``cmp A B`` (asm.layout) compares by the network's own fast weights: it stores ``eq`` under
the key A leaves in ``__cmk`` (``mov_A___cmk``), then recalls the table ``__cmt`` under the
key B leaves there (``mov_B___cmk``, or the literal's pattern from a ``put``). With Hadamard
codes both keys are clean codes and the answer is exact. With random codes each key is a
recalled pattern, crosstalk included, and two keys of one symbol through two connections are
not the same vector: a table that recalls ``ne`` for equal symbols (or ``eq`` for unequal
ones) answers wrong with no fault, and the per-connection margins of
:mod:`neurovm.nvm.capacity` do not see it (a held-out campaign: 6 of 13 ``x8`` networks
that compare random-coded registers went wrong without a warning).

:func:`compare_margin` replays the store and the recall of every site, for every pair of
symbols the two sides can hold, from W(0) (one comparison at a time: the table's erase after
each comparison is not followed), and returns the smallest decoding margin of the answer. A
side walked by a chain of recalls is compared with its clean codes and with the worst patterns
the chain leaves (:func:`~neurovm.nvm.capacity.drifted_patterns`): a held-out campaign found a
counter at ``x12`` whose ``cmp`` answered ``ne`` for equal symbols after three recalls, with
no warning from the clean codes.
"""

from __future__ import annotations

import numpy as np
import torch

from neurovm.asm.checks import CMP_KEY, CMP_VAL
from neurovm.machine import mov_name
from neurovm.nvm.codec import DECODE_THRESHOLD
from neurovm.nvm.learning import sigma

TABLE = "__cmt"


def _sides(compiled) -> set[tuple[str, str, bool]]:
    """The comparison sites ``(A, B, B is a literal symbol)`` of the program's code."""
    regs = {r.name for r in compiled.program.registers}
    sites = set()
    for ins in compiled.program.code:
        parts = ins.note.split()
        if len(parts) == 4 and parts[0] == "cmp" and parts[3] == "1/5":
            sites.add((parts[1], parts[2], parts[2] not in regs))
    return sites


def _keys(compiled, register: str, drifted: dict) -> tuple[list[str], torch.Tensor]:
    """Every symbol of ``register`` and the key ``[S, N_cmk]`` its ``mov`` leaves in __cmk:
    from its clean code, and again from the worst pattern a chain of recalls leaves for it
    (``drifted``, :func:`~neurovm.nvm.capacity.drifted_patterns`), so a symbol may come twice."""
    codec = compiled.codecs[register]
    w = compiled.weights[mov_name(register, CMP_KEY)].double()
    extra = drifted.get(register, {})
    symbols = list(codec.symbols) + [s for s in codec.symbols if s in extra]
    x = np.concatenate([codec.patterns, *([np.stack([extra[s] for s in codec.symbols
                                                      if s in extra])] if extra else [])])
    return symbols, sigma(torch.from_numpy(x).double() @ w.T)


def compare_margin(compiled, drifted: dict | None = None) -> tuple[float, str, str, str] | None:
    """The smallest margin ``(margin, site, symbol of A, symbol of B)`` by which a ``cmp``
    site's answer (``eq`` for equal symbols, ``ne`` otherwise) beats the other answer, over
    the sites with a random codec on some side; None when no such site exists. ``drifted``
    (:func:`~neurovm.nvm.capacity.drifted_patterns`): compare those patterns too."""
    codecs = compiled.codecs
    if TABLE not in compiled.weights:
        return None
    key_codec, val_codec = codecs[CMP_KEY], codecs[CMP_VAL]
    table = compiled.weights[TABLE].double()  # [N_cmv, N_cmk]
    eq = torch.from_numpy(val_codec.patterns[val_codec.index["eq"]]).double()
    i_eq, i_ne = val_codec.index["eq"], val_codec.index["ne"]
    worst, drifted = None, drifted or {}
    for a, b, literal in sorted(_sides(compiled)):
        sides = [a] if literal else [a, b]
        if all(codecs[r].kind != "random" for r in (*sides, CMP_KEY, CMP_VAL)):
            continue
        syms_a, keys_a = _keys(compiled, a, drifted)
        if literal:
            syms_b = [b]
            keys_b = torch.from_numpy(key_codec.patterns[[key_codec.index[b]]]).double()
        else:
            syms_b, keys_b = _keys(compiled, b, drifted)
        # store eq under key A (eq. 4), then recall under key B, for every pair at once:
        # W' k_B = W k_B + (eq - W k_A) (k_A . k_B) / N
        rest = eq[None, :] - keys_a @ table.T  # [S_A, N_cmv]
        dots = keys_a @ keys_b.T / keys_a.shape[1]  # [S_A, S_B]
        pre = (keys_b @ table.T)[None, :, :] + rest[:, None, :] * dots[:, :, None]
        sims = val_codec.similarities(sigma(pre).numpy())  # [S_A, S_B, S_cmv]
        same = np.array([[x == y for y in syms_b] for x in syms_a])
        right = np.where(same, sims[..., i_eq], sims[..., i_ne])
        wrong = np.where(same, sims[..., i_ne], sims[..., i_eq])
        margin = right - wrong  # (cap32 X3: an answer no better than 0.5 is none at all)
        margin = np.where(right <= DECODE_THRESHOLD, np.minimum(margin, right - DECODE_THRESHOLD), margin)
        i, j = np.unravel_index(int(np.argmin(margin)), margin.shape)
        if worst is None or margin[i, j] < worst[0]:
            worst = (float(margin[i, j]), f"cmp {a} {b}", syms_a[i], syms_b[j])
    return worst
