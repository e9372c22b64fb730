"""Reading the symbolic state back from cube positions: the on-top relation of paper eq. 10
(the only source of the symbolic distance, §3.4) and, for observations and pictures, towers.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping

import numpy as np

from neurovm.blocks.vocabulary import checked_block_number as block_number
from neurovm.errors import show
from neurovm.sim.geometry import CUBE_SIDE, base_positions

Towers = list[list[str]]


def _centre(value: object) -> bool:
    """Whether ``value`` is a centre: three real numbers (kin32 X3: ["0", "0", "0"] and
    True were read as numbers, [[x], [y], [z]] was flattened, and towers_from_positions then
    failed on them in numpy)."""
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf" and value.shape == (3,)
    return (isinstance(value, (list, tuple)) and len(value) == 3
            and all(isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
                    for v in value))


def _checked_positions(positions: object) -> tuple[list[str], np.ndarray]:
    """The block names in order and their centres [n, 3]; sim30 A7: None, a centre of two
    numbers or of text failed in numpy, and a NaN centre was read as standing on base 0."""
    if not isinstance(positions, Mapping):
        raise TypeError(f"positions must be a dict of block name -> [x, y, z], got "
                        f"{type(positions).__name__}")
    names = sorted(positions, key=block_number)
    if bad := next((name for name in names if not _centre(positions[name])), None):
        raise ValueError(f"positions: every centre must be [x, y, z] (three numbers), got "
                         f"{bad}: {show(positions[bad])}")
    xyz = np.array([positions[name] for name in names], dtype=float).reshape(len(names), 3)
    if not np.isfinite(xyz).all():
        raise ValueError(f"positions: a centre is not finite, got {positions!r:.80}")
    return names, xyz


def on_top_relation(positions: dict[str, np.ndarray]) -> dict[str, str | None]:
    """Paper eq. 10: for each block, the lowest block above it within s/2 in x and y.

    ``positions`` maps block names to centres, shape [3]. Blocks with nothing on top map to
    None. Ties in z are broken by name so the result never depends on dict order.
    """
    return _on_top(*_checked_positions(positions))


def _on_top(names: list[str], xyz: np.ndarray) -> dict[str, str | None]:
    result: dict[str, str | None] = {}
    for i, name in enumerate(names):
        near = np.max(np.abs(xyz[:, :2] - xyz[i, :2]), axis=1) < CUBE_SIDE / 2
        above = near & (xyz[:, 2] > xyz[i, 2])
        candidates = np.flatnonzero(above)
        if candidates.size == 0:
            result[name] = None
        else:
            result[name] = names[int(candidates[np.argmin(xyz[candidates, 2])])]
    return result


def towers_from_positions(positions: dict[str, np.ndarray], num_bases: int) -> Towers:
    """Read towers (one list per base, bottom to top) from cube centres.

    The rule, which places every block exactly once:

    1. Chains: a block that no other block is on top of (eq. 10) starts a chain, which
       follows ``on_top`` upwards. Chains start lowest first (ties by name); a block that
       two chains would both reach (two blocks under one tilted block) stays in the first.
    2. Each chain goes to a base of its own, the nearest (in x, y) to its bottom block that
       no chain nearer to it has taken (chain-base pairs taken nearest first), however far
       that is: a cube knocked off the arc, or a chain standing on a fallen cube, still shows
       up at a base rather than vanishing, and a cube knocked off a tower and lying beside it
       shows up on a free base, not on top of the tower it lies beside (metric36 X1: stacked
       there, ``final`` showed a goal pair that ``missing_pairs`` said the world lacks).
    3. Only where more chains than bases are left (more blocks than bases) does a chain go
       to the nearest base whatever holds it, and chains sent to one base are stacked in the
       order of their bottoms' heights.

    So the reading's on-top pairs are the eq. 10 pairs wherever every block has a base of
    its own. Only the on-top pairs matter to the symbolic distance; this reading exists for
    observations and pictures. A tower read this way may be taller than MAX_HEIGHT.
    """
    bases_xy = base_positions(num_bases)[:, :2]  # [k, 2]
    names, xyz = _checked_positions(positions)
    centre = dict(zip(names, xyz))  # (kin32 X3: the centres as checked, not as given)
    on_top = _on_top(names, xyz)
    supported = {upper for upper in on_top.values() if upper is not None}
    bottoms = sorted(
        (name for name in on_top if name not in supported),
        key=lambda name: (float(centre[name][2]), block_number(name)),
    )
    chains: list[tuple[str, list[str]]] = []
    placed: set[str] = set()
    for bottom in bottoms:
        chain: list[str] = []
        block: str | None = bottom
        while block is not None and block not in placed:
            chain.append(block)
            placed.add(block)
            block = on_top[block]
        chains.append((bottom, chain))
    far = np.array([np.linalg.norm(bases_xy - centre[bottom][:2], axis=1)
                    for bottom, _ in chains]).reshape(len(chains), num_bases)  # [chains, k]
    base_of: dict[int, int] = {}
    for c, k in sorted(np.ndindex(far.shape), key=lambda ck: (float(far[ck]), ck)):
        if c not in base_of and k not in base_of.values():
            base_of[c] = k  # (each chain its own base, nearest pairs first)
    chains_at: list[list[tuple[float, list[str]]]] = [[] for _ in range(num_bases)]
    for c, (bottom, chain) in enumerate(chains):
        k = base_of.get(c, int(np.argmin(far[c])))  # (more chains than bases: stacked)
        chains_at[k].append((float(centre[bottom][2]), chain))
    towers: Towers = []
    for at in chains_at:
        at.sort(key=lambda item: item[0])
        towers.append([name for _, chain in at for name in chain])
    return towers
