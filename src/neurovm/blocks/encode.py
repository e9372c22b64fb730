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

    return {c: torch.stack([compiled.compile_memory(c, dict(m[c])) for m in memories])
            for c in PROBLEM_CONNECTIONS}
