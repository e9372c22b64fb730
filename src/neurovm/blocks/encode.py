"""A problem as per-instance initial weights of the NVM (paper §3.2).

The problem's start and goal enter the compiled network as weights of ``loc_of``, ``obj_at``
and ``goal``: one fast store-erase step per key-value pair of
:func:`neurovm.blocks.machine.problem_memories`. A batch of problems gives one weight matrix
per instance, ``[B, N, M]``. Needs torch (through :mod:`neurovm.nvm`); nothing else in
``blocks`` does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from neurovm.blocks.machine import PROBLEM_CONNECTIONS
from neurovm.errors import show

if TYPE_CHECKING:
    import torch

    from neurovm.nvm import CompiledNVM


def problem_weights(compiled: CompiledNVM,
                    memories: Sequence[Mapping[str, Mapping[str, str]]]) -> dict[str, torch.Tensor]:
    """``loc_of``, ``obj_at``, ``goal`` of every instance: ``[B, N, M]`` float64 each.

    Args:
        compiled: the compiled restacking program.
        memories: one :func:`~neurovm.blocks.machine.problem_memories` per instance.
    """
    import torch

    from neurovm.nvm import CompiledNVM

    if not isinstance(compiled, CompiledNVM):  # (api35 X9: "no attribute 'compile_memory'")
        raise TypeError(f"compiled must be a CompiledNVM (compiled_restack), got "
                        f"{type(compiled).__name__}")
    if isinstance(memories, (str, bytes, Mapping)) or not isinstance(memories, Sequence) \
            or not memories:  # (api35 X9: [] was torch's "stack expects a non-empty TensorList")
        raise TypeError("memories must be a list of problem_memories(problem), one per "
                        f"instance (at least one), got {type(memories).__name__}")
    for i, m in enumerate(memories):
        if not isinstance(m, Mapping) or any(c not in m for c in PROBLEM_CONNECTIONS):
            raise ValueError(f"memories[{i}] must be problem_memories(problem), with "
                             f"{', '.join(PROBLEM_CONNECTIONS)}; got {show(m)}")
    return {c: torch.stack([compiled.compile_memory(c, dict(m[c])) for m in memories])
            for c in PROBLEM_CONNECTIONS}
