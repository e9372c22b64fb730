"""The blocks-world task (paper §3.1): problems, the restacking program, a symbolic world.

Standard library and numpy only; the neural and physics parts live in ``nvm`` and ``sim``.
"""

from neurovm.blocks.problem import (
    Problem,
    all_problems,
    all_states,
    format_problem,
    format_towers,
    load_problem,
    load_problems,
    on_top_pairs,
    sample_problem,
    save_problems,
    symbolic_distance,
)
from neurovm.blocks.symbolic_world import SymbolicWorld, WorldError, parse_pose, pose_symbol

__all__ = [
    "Problem",
    "SymbolicWorld",
    "WorldError",
    "all_problems",
    "all_states",
    "format_problem",
    "format_towers",
    "load_problem",
    "load_problems",
    "on_top_pairs",
    "parse_pose",
    "pose_symbol",
    "sample_problem",
    "save_problems",
    "symbolic_distance",
]
