"""The symbolic distance (paper §3.4): goal on-top pairs the final state does not hold.

On-top pairs ``(b, b')`` say that block ``b'`` stands directly on block ``b``. In the
symbolic world they are read from towers; in the embodied world from the final cube
positions by eq. 10 (:meth:`neurovm.sim.world.World.on_top`), never from reconstructed
towers. Standard library only.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from neurovm.errors import show


def towers_arg(value: object, name: str) -> list[Sequence[str]]:
    """A towers argument of a public call as a list: a TypeError naming it for None, a str
    (its characters taken as towers) or towers that are not lists of block names
    (fuzz26 A13: symbolic_distance(goal, "xx") returned 1, None failed inside)."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise TypeError(f"{name} must be a list of towers (lists of block names), "
                        f"got {show(value)}")
    towers = list(value)
    for k, tower in enumerate(towers):
        if isinstance(tower, (str, bytes)) or not isinstance(tower, Sequence) or not all(
                isinstance(b, str) for b in tower):
            raise TypeError(f"{name}[{k}] must be a list of block names, got {show(tower)}")
    return towers


def on_top_pairs(towers: Iterable[Sequence[str]]) -> set[tuple[str, str]]:
    """Every ``(b, b')`` with ``b'`` directly on top of ``b`` (api35 X7: a str, or a tower
    that is one, was read as towers of its characters: ``["b0b1"]`` gave ``('b', '0')``)."""
    towers = towers_arg(towers, "towers")
    return {(tower[i], tower[i + 1]) for tower in towers for i in range(len(tower) - 1)}


def pairs_of_relation(on_top: Mapping[str, str | None]) -> set[tuple[str, str]]:
    """The pairs ``(b, b')`` of an on-top relation ``b -> b'`` (None: nothing on ``b``).

    Eq. 10 read from cube positions (:meth:`neurovm.sim.world.World.on_top`) has this form.
    """
    return {(below, above) for below, above in on_top.items() if above is not None}


def symbolic_distance_of_pairs(
    goal_towers: Iterable[Sequence[str]], final_pairs: Iterable[tuple[str, str]]
) -> int:
    """Paper §3.4: goal pairs ``(b, b')`` (``b'`` on ``b``) missing from ``final_pairs``.

    In the embodied world ``final_pairs`` are the eq. 10 pairs of the final cube positions,
    never pairs read from reconstructed towers: a cube knocked off its tower and lying
    beside it is on top of nothing, wherever a towers reading would stack it.
    """
    return len(on_top_pairs(towers_arg(goal_towers, "goal_towers")) - set(final_pairs))


def symbolic_distance(
    goal_towers: Iterable[Sequence[str]], final_towers: Iterable[Sequence[str]]
) -> int:
    """Paper §3.4: pairs ``(b, b')`` with ``b'`` on ``b`` in the goal but not in the final state.

    A goal block standing on a base counts nothing, wherever it ends up. For symbolic
    towers (a problem, the symbolic world); the embodied world uses
    :func:`symbolic_distance_of_pairs` with the eq. 10 pairs.
    """
    final = towers_arg(final_towers, "final_towers")  # (each checked once)
    return len(on_top_pairs(towers_arg(goal_towers, "goal_towers")) - on_top_pairs(final))
