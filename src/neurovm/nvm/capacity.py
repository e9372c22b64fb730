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
from neurovm.nvm.codec import DECODE_THRESHOLD
from neurovm.nvm.learning import TANH1, sigma

#: Smallest decoding margin (best minus second similarity) accepted without a warning.
MIN_MARGIN = 0.5


class CapacityWarning(UserWarning):
    """A layer is too small for its codes: recalls come back with thin decoding margins."""


class CapacityError(NeurovmError):
    """A layer is too small for its codes: a stored association recalls the wrong symbol."""


def pattern_crosstalk(codec) -> float:
    """Largest |similarity| between two distinct patterns of a codec (0 for Hadamard)."""
    from neurovm.nvm.codec import Codec

    if not isinstance(codec, Codec):  # (cap32 X8)
        raise TypeError(f"codec must be a Codec, got {type(codec).__name__}")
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
    _checked_args(compiled, MIN_MARGIN, True)
    prog = compiled.program
    if not isinstance(connection, str):
        raise TypeError(f"connection must be a connection's name, got {connection!r:.40}")
    if connection not in prog.connections_by_name:
        raise ValueError(f"unknown connection {connection!r:.60} of {prog.source_file}")
    c = prog.connection(connection)
    pairs = prog.memories.get(connection, {})
    if not pairs or prog.register(c.dst).real:
        return 1.0, None
    keys, vals = compiled.codecs[c.src], compiled.codecs[c.dst]
    names = list(pairs)
    x = torch.from_numpy(keys.patterns[[keys.index[k] for k in names]])  # [K, N_src]
    acts = sigma(x @ compiled.weights[connection].detach().T).numpy()  # [K, N_dst]
    sims = vals.similarities(acts)  # [K, S_dst]
    want = np.array([vals.index[pairs[k]] for k in names])
    right = sims[np.arange(len(names)), want]
    sims[np.arange(len(names)), want] = -np.inf
    margin = right - sims.max(1) if sims.shape[1] > 1 else right + 1.0
    # a recall no better than DECODE_THRESHOLD names no symbol, however far the others lie
    # (cap32 X1: 'yes' alone at 0.37, margin 1.37; 'a' at 0.08 beside 'b' at -1.08: exit 0)
    margin = np.where(right <= DECODE_THRESHOLD, np.minimum(margin, right - DECODE_THRESHOLD), margin)
    i = int(np.argmin(margin))
    return float(margin[i]), names[i]


def _check_distinct_codes(compiled, random: set[str], strict: bool) -> None:
    """cap32 X4: two symbols of a random codec drawn the same pattern are one symbol to the
    network: the later decodes as the earlier wherever it stands (a register the code only
    declares read 'x' for its initial 'nil' at tick 0, in 2 random neurons for 3 symbols),
    and no connection's margin sees it where no connection stores them. A CapacityError
    (``strict``) or a warning."""
    from neurovm.nvm.suggest import more_neurons, same_codes

    for name in sorted(random):
        cd = compiled.codecs[name]
        if (same := same_codes(cd)) is None:
            continue
        i, j = same
        text = (f"{compiled.program.source_file}: layer {name!r} ({cd.described()}) is too "
                f"small: symbols {cd.symbols[i]!r} and "
                f"{cd.symbols[j]!r} drew the same random code, and the network reads one as the"
                " other; give it more neurons" + more_neurons(compiled, name, lambda c2, n=name: (
                    same_codes(c2.codecs[n]) is None), "its symbols draw distinct codes"))
        if strict:
            raise CapacityError(text)
        warnings.warn(CapacityWarning(text), stacklevel=4)


def _checked_args(compiled, min_margin, strict) -> tuple[float, bool]:
    """cap32 X8: check_capacity's arguments, a TypeError or ValueError in one line (a NaN
    min_margin silenced every margin warning, "a" or None failed in a comparison, a string
    for compiled in an attribute lookup)."""
    import math
    import numbers

    from neurovm.nvm.compile import CompiledNVM
    from neurovm.trace import checked_bool

    if not isinstance(compiled, CompiledNVM):
        raise TypeError(f"compiled must be a CompiledNVM (compile_program's), got "
                        f"{type(compiled).__name__}")
    if isinstance(min_margin, bool) or not isinstance(min_margin, numbers.Real):
        raise TypeError(f"min_margin must be a number, got {min_margin!r:.40}")
    if not (math.isfinite(min_margin) and 0 <= min_margin <= 2):
        raise ValueError(f"min_margin must be from 0 to 2 (a difference of two similarities), "
                         f"got {min_margin!r:.40}")
    return float(min_margin), checked_bool(strict, "strict")


def check_capacity(compiled, min_margin: float = MIN_MARGIN, strict: bool = True) -> dict[str, float]:
    """Margins of every connection touching a random codec; warns (CapacityWarning) for
    each one under ``min_margin``, naming the layer to enlarge, and raises CapacityError for
    the first one at 0 or below (``strict=False``: warns for those too). Returns connection
    -> smallest margin."""
    from neurovm.nvm.chain_rules import (
        check_branch_puts,
        check_mixed_chains,
        check_rewritten_tables,
        check_walked_comparisons,
    )
    from neurovm.nvm.cycle_rules import check_cycles, check_rin_jumps, check_stored_tables
    from neurovm.nvm.suggest import more_neurons

    min_margin, strict = _checked_args(compiled, min_margin, strict)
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
            text = (f"{prog.source_file}: layer {layer!r} ({cd.described()}) is too"
                    f" small: connection {c.name!r} recalls"
                    f" key {key!r} with decoding margin {margin:.2f}"
                    + (" (a wrong symbol or none)" if broken else f" (< {min_margin})")
                    + "; give it more neurons" + more_neurons(  # (prog33 X3: which size)
                        compiled, layer, lambda c2, n=c.name: recall_margins(c2, n)[0] >= min_margin,
                        f"{c.name!r} recalls every key with a margin of {min_margin} or more"))
            if broken and strict:
                raise CapacityError(text)
            warnings.warn(CapacityWarning(text), stacklevel=3)
    _check_distinct_codes(compiled, random, strict)
    _check_real_recalls(compiled, random, strict)
    check_mixed_chains(compiled, random)
    if not check_rewritten_tables(compiled, random):  # (one warning per table's stores)
        check_stored_tables(compiled, random)
    check_branch_puts(compiled, random)
    check_cycles(compiled, random)
    check_rin_jumps(compiled, random)
    chain, drifted = _follow_chains(compiled, CHAIN_ROUNDS)
    if not _check_comparisons(compiled, min_margin, strict, drifted):
        check_walked_comparisons(compiled, drifted, random)
    if chain is not None:
        sim, layer, symbol, depth = chain
        cd = compiled.codecs[layer]
        warnings.warn(CapacityWarning(
            f"{prog.source_file}: layer {layer!r} ({cd.described()}) loses symbol {symbol!r} after {depth} recalls in a"
            f" row (similarity {sim:.2f}): crosstalk of random codes compounds along chains of"
            " recalls, and the NVM may part from the RVM; give the random layers more neurons"
            + more_neurons(compiled, layer, lambda c2: chained_recalls(c2) is None,
                           "no chain of recalls loses a symbol")), stacklevel=3)
    return out


#: How far a real register's recalled value may lie from its stored vector (the traces'
#: tolerance, :func:`neurovm.trace.first_divergence`: absolute or relative).
REAL_TOLERANCE = 1e-4


def _worst_real_recall(compiled, c, w: torch.Tensor) -> tuple[float, str]:
    """The largest error (absolute, relative past 1: the traces' measure) with which
    connection ``c`` into a real register gives back a stored vector from its clean key,
    computed in ``w``'s dtype, and that key (grad32 X6: weights that require grad, a
    network to differentiate, failed in numpy())."""
    w = w.detach()
    pairs, keys = compiled.program.memories[c.name], compiled.codecs[c.src]
    names = [k for k in pairs if k in keys.index]
    x = torch.from_numpy(keys.patterns[[keys.index[k] for k in names]]).to(w)
    want = np.array([pairs[k] for k in names], dtype=np.float64)
    # the key as put (x) and as a recall leaves it, sigma in the run's dtype both ways the
    # tick takes (prob30 A4: float16's tanh(1) / tanh(1) is 1 + 2**-10, so every recalled
    # angle came back 0.1 % large, 3e-4 rad at 0.3, past what the clean key showed)
    # (diff36 X2: all keys in one product round differently from a run's recall of one
    # key, `x @ w.T` of a [1, N] row: in float32 [3e4, 0.1] beside [0.1, -0.3] came back
    # 3e-4 to 8e-4 off in a run where the product of all keys said 1e-4; both are replayed)
    inv = torch.tensor(1.0 / TANH1, dtype=x.dtype, device=x.device)
    err = np.max([np.abs(got.double().cpu().numpy() - want) for k in (
        x, x.tanh() * inv, sigma(x)) for got in (k @ w.T, torch.cat([
            k[i:i + 1] @ w.T for i in range(len(k))]))], axis=0) / np.maximum(1.0, np.abs(want))
    return float(err.max()), names[int(err.max(1).argmax())]


def _check_real_recalls(compiled, random: set[str], strict: bool) -> None:
    """A real register recalled through random keys: no sigma saturates the crosstalk away,
    so each clean key's recall must give its stored vector to REAL_TOLERANCE (valid16 A3: at
    128 random neurons per symbol [1, 0, 0] came back [0.989, 0.097, -0.287], exit 0). Past
    it a CapacityError (``strict``) or a warning."""
    from neurovm.nvm.chain_rules import stored_names

    prog = compiled.program
    stored = stored_names(prog)
    for c in prog.connections:
        pairs = prog.memories.get(c.name, {})
        if c.src not in random or not prog.register(c.dst).real:
            continue
        worst, key = (_worst_real_recall(compiled, c, compiled.weights[c.name])
                      if len(pairs) >= 2 else (0.0, ""))
        if worst <= REAL_TOLERANCE:
            if c.plastic and c.name in stored:  # (valid27 B2: what a run stores, unseen)
                warnings.warn(CapacityWarning(
                    f"{prog.source_file}: the plastic table {c.name!r} stores vectors of the "
                    f"real register {c.dst!r} under random codes of {c.src!r}: each key's "
                    "crosstalk leaks into the others' vectors, which come back off (no sigma "
                    f"cleans a real value; 0.1 off at x256); give {c.src!r} Hadamard codes "
                    f"(.codec {c.src} SIZE)"), stacklevel=4)
            continue
        text = (f"{prog.source_file}: connection {c.name!r} recalls the real register "
                f"{c.dst!r} from random codes of {c.src!r}: key {key!r} comes back off its "
                f"vector by {worst:.3g} (crosstalk; a real value has no sigma to clean it, and "
                f"the traces must agree to {REAL_TOLERANCE:g}); give {c.src!r} Hadamard codes "
                f"(.codec {c.src} SIZE)")
        if strict:
            raise CapacityError(text)
        warnings.warn(CapacityWarning(text), stacklevel=4)


def check_real_precision(compiled, weights: dict[str, torch.Tensor], dtype: torch.dtype) -> None:
    """Every stored vector of a real register recalled from its clean key in the run's
    ``dtype`` to REAL_TOLERANCE (valid17 A2: Hadamard keys, float32, a table holding 1e4
    beside 0.1 gave 0.0996, exit 0: W = sum v k^T / N keeps 24 bits for both), else a
    one-line CapacityError naming ``--dtype float64``. Random keys: :func:`_check_real_recalls`."""
    prog = compiled.program
    for c in prog.connections:
        pairs = prog.memories.get(c.name, {})
        keys = compiled.codecs.get(c.src)
        if not prog.register(c.dst).real or len(pairs) < 2 or keys is None or keys.kind == "random":
            continue
        worst, key = _worst_real_recall(compiled, c, weights[c.name])
        why = ("float16 keeps 11 bits, and a key a recall left reads 1 + 2**-10"
               if dtype == torch.float16 else  # (prob30 A4)
               "its values span too many orders of magnitude for the dtype's precision")
        if worst > REAL_TOLERANCE:
            raise CapacityError(
                f"{prog.source_file}: connection {c.name!r} recalls the real register {c.dst!r} "
                f"in {str(dtype).removeprefix('torch.')} with key {key!r} off its vector by "
                f"{worst:.3g} ({why}; the traces must agree to {REAL_TOLERANCE:g}): "
                + ("run in float32 or float64" if dtype == torch.float16 else
                   "run with --dtype float64, or scale the table" if dtype != torch.float64
                   else "scale the table"))
    _warn_wide_plastic_tables(compiled, dtype)


#: A real register's known values spanning this ratio (largest / smallest, at least 1) can
#: share a float32 table only to about 1e-4: a plastic table stored at run time warns.
WIDE_RATIO = 1e4


def _warn_wide_plastic_tables(compiled, dtype: torch.dtype) -> None:
    """valid18 A1: a plastic table into a real register fills at run time (``store``), where
    no replay sees it: [1e5] stored beside [0.1] gave 0.0996 in float32, exit 0. Where the
    values of the register's tables span WIDE_RATIO, such a table warns outside float64."""
    if dtype == torch.float64:
        return
    prog = compiled.program
    for c in prog.connections:
        if not c.plastic or not prog.register(c.dst).real:
            continue
        vals = [abs(x) for d in prog.connections if d.dst == c.dst
                for v in prog.memories.get(d.name, {}).values() for x in v if x != 0]
        if vals and max(vals) / max(1.0, min(vals)) >= WIDE_RATIO:
            warnings.warn(CapacityWarning(
                f"{prog.source_file}: the plastic connection {c.name!r} into the real register "
                f"{c.dst!r} can store values from {min(vals):.3g} to {max(vals):.3g} at run "
                f"time, which {str(dtype).removeprefix('torch.')} may not hold together in "
                f"one table to the traces' {REAL_TOLERANCE:g}: run with --dtype float64"),
                stacklevel=4)
            return


def _check_comparisons(compiled, min_margin: float, strict: bool, drifted: dict) -> bool:
    """The ``cmp`` sites with random codes (:mod:`neurovm.nvm.compare_check`): a margin
    under ``min_margin`` warns, one at 0 or below (a wrong answer) is a CapacityError. With
    the patterns chains of recalls leave (``drifted``) a wrong answer only warns: whether a
    run meets such a pattern depends on its input and path, like the chain check's loss.
    True when it warned."""
    from neurovm.nvm.compare_check import compare_margin
    from neurovm.nvm.suggest import compare_hint

    found = compare_margin(compiled)
    after = None
    if drifted and (found is None or found[0] >= min_margin):
        found, after = compare_margin(compiled, drifted), "after a chain of recalls "
    if found is None or found[0] >= min_margin:
        return False
    margin, site, x, y = found
    broken = margin <= 0
    text = (f"{compiled.program.source_file}: `{site}` with random codes answers "
            f"{'wrongly' if broken else 'with a thin margin'} for {x!r} against {y!r} "
            f"{after or ''}(margin {margin:.2f}{'' if broken else f' < {min_margin}'}): the "
            "keys the two sides leave in the comparison layer differ by their crosstalk"
            f"{' and the drift' if after else ''}; give the compared registers more neurons"
            + compare_hint(compiled, site, min_margin, bool(after)) + " or Hadamard codes")
    if broken and strict and not after:
        raise CapacityError(text)
    warnings.warn(CapacityWarning(text), stacklevel=4)
    return True


#: Rounds of chained recalls :func:`chained_recalls` follows at most; it stops sooner where
#: every pattern has settled (cap32 X6: at 32, then the bound, a 3-symbol table with a fixed
#: point s0 -> s0 and a swap s1 <-> s2 at x64 still lost 0.025 a round there: s0 was gone at
#: the 33rd recall, no word, the NVM faulted; one seed of 40).
CHAIN_ROUNDS = 256
#: A pattern that loses less similarity than this in CHAIN_PATIENCE rounds has settled.
CHAIN_TOLERANCE = 1e-3
CHAIN_PATIENCE = 8


def chained_recalls(compiled, rounds: int = CHAIN_ROUNDS) -> tuple[float, str, str, int] | None:
    """Crosstalk compounds when a recalled pattern (``sigma`` of a sum, not a clean code) is
    the key of the next recall, as in a successor table walked by self-recall (``recall
    nxt`` with ``.connection nxt x x``). Follows every symbol's worst pattern through the
    program's self-recall tables (user connections from a random register into itself) for
    up to ``rounds`` recalls in a row; other connections (``mov``, the firmware's) are not
    followed: their crosstalk adds up differently and the check would cry wolf. Returns ``(similarity, register, symbol, recalls)`` for the first pattern
    that no longer names its symbol (its own similarity at most DECODE_THRESHOLD, or another
    symbol as close), or None when every chain still decodes."""
    return _follow_chains(compiled, _checked_rounds(compiled, rounds))[0]


def _checked_rounds(compiled, rounds) -> int:
    """cap32 X8: rounds a whole number of at least 1 (0 said no chain loses a symbol)."""
    import numbers

    _checked_args(compiled, MIN_MARGIN, True)
    if isinstance(rounds, bool) or not isinstance(rounds, numbers.Integral):
        raise TypeError(f"rounds must be an integer, got {rounds!r:.40}")
    if rounds < 1:
        raise ValueError(f"rounds must be at least 1, got {rounds}")
    return int(rounds)


def drifted_patterns(compiled, rounds: int = CHAIN_ROUNDS) -> dict[str, dict[str, np.ndarray]]:
    """Register -> symbol -> the worst pattern (least like its code) that the chains of
    :func:`chained_recalls` leave in that register for that symbol, float64 [N]; registers
    and symbols no self-recall chain reaches are absent (they hold clean codes)."""
    return _follow_chains(compiled, _checked_rounds(compiled, rounds))[1]


def _follow_chains(compiled, rounds: int):
    """(the first pattern lost, as :func:`chained_recalls`, or None; the worst patterns).

    Each round recalls from every symbol's latest pattern (the worst of the round's where
    several keys give one symbol) and keeps each symbol's worst so far; it stops where no
    symbol's worst has fallen CHAIN_TOLERANCE in CHAIN_PATIENCE rounds (cap32 X6: a worst kept
    only when it fell 1e-3 in one round froze a drift of 0.0009 a round at 0.56, and the NVM
    lost that symbol 25 recalls later)."""
    from neurovm.nvm.codec import DECODE_THRESHOLD

    prog = compiled.program
    conns = [c for c in prog.connections if c.kind == "user" and c.src == c.dst
             and prog.memories.get(c.name) and not prog.register(c.dst).real]
    worst: dict[str, dict[str, np.ndarray]] = {}  # register -> symbol -> its worst pattern
    score: dict[tuple[str, str], float] = {}  # (register, symbol) -> that pattern's similarity
    latest: dict[str, dict[str, np.ndarray]] = {}  # register -> symbol -> the last round's
    history: list[dict[tuple[str, str], float]] = []
    for depth in range(1, rounds + 1):
        now: dict[str, dict[str, tuple[float, np.ndarray]]] = {}
        for c in conns:
            keys, vals = compiled.codecs[c.src], compiled.codecs[c.dst]
            if keys.kind != "random":
                continue
            pairs = prog.memories[c.name]
            names = [k for k in pairs if k in keys.index]
            mine = latest.get(c.src, {})
            x = np.stack([mine.get(k, keys.patterns[keys.index[k]]) for k in names])
            acts = sigma(torch.from_numpy(x) @ compiled.weights[c.name].detach().T.double()).numpy()
            sims = vals.similarities(acts)  # [K, S_dst]
            for i, k in enumerate(names):
                y = pairs[k]
                j = vals.index[y]
                own = float(sims[i, j])
                other = float(np.delete(sims[i], j).max()) if sims.shape[1] > 1 else -1.0
                if own <= DECODE_THRESHOLD or other >= own:
                    return (own, c.dst, str(y), depth), worst
                if own < now.setdefault(c.dst, {}).get(y, (np.inf, None))[0]:
                    now[c.dst][y] = (own, acts[i])
                if own < score.get((c.dst, y), np.inf):
                    score[(c.dst, y)] = own
                    worst.setdefault(c.dst, {})[y] = acts[i]
        latest = {r: {y: a for y, (_, a) in ys.items()} for r, ys in now.items()}
        history.append(dict(score))
        before = history[-1 - CHAIN_PATIENCE] if len(history) > CHAIN_PATIENCE else {}
        if len(history) > CHAIN_PATIENCE and all(
                v >= before.get(k, np.inf) - CHAIN_TOLERANCE for k, v in score.items()):
            break
    from neurovm.nvm.cycle_rules import walk_from_clean_codes

    return walk_from_clean_codes(compiled, conns, rounds), worst

