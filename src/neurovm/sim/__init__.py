"""The embodied world: PyBullet physics, the Poppy Ergo Jr, inverse kinematics, pictures, Gym env.

Importing this package is cheap: it registers the Gymnasium id ``neurovm/PoppyBlocks-v0``
(the env module, and with it PyBullet, loads only when ``gymnasium.make`` is called) and
imports the submodules on first use of a name from them::

    from neurovm.sim import World, pose_table
"""

from __future__ import annotations

import importlib
from typing import Any

ENV_ID = "neurovm/PoppyBlocks-v0"

_EXPORTS = {
    "World": "world",
    "MotionResult": "motion",
    "base_position": "geometry",
    "base_positions": "geometry",
    "base_yaw": "geometry",
    "fingertip_targets": "geometry",
    "on_top_relation": "readings",
    "towers_from_positions": "readings",
    "pose_table": "ik",
    "pose_table_report": "ik",
    "pose_symbols": "ik",
    "location_symbol": "ik",
    "render_still": "render",
    "MotionRecorder": "render",
    "PoppyBlocksEnv": "env",
    "PayEndDistance": "env",
    "WorldSetting": "perturb",
    "DEFAULT_WORLD": "perturb",
    "PRESETS": "perturb",
    "parse_world": "perturb",
}

__all__ = [  # noqa: RUF022 - grouped by module, like _EXPORTS
    "ENV_ID",
    "World",
    "MotionResult",
    "base_position",
    "base_positions",
    "base_yaw",
    "fingertip_targets",
    "on_top_relation",
    "towers_from_positions",
    "pose_table",
    "pose_table_report",
    "pose_symbols",
    "location_symbol",
    "render_still",
    "MotionRecorder",
    "PoppyBlocksEnv",
    "PayEndDistance",
    "WorldSetting",
    "DEFAULT_WORLD",
    "PRESETS",
    "parse_world",
]


def _register() -> None:
    try:
        import gymnasium
    except ImportError:  # the env is optional for users of the world alone
        return
    if ENV_ID not in gymnasium.registry:
        from gymnasium.envs.registration import WrapperSpec

        # outside gymnasium.make's TimeLimit, to pay the end distance it truncates at (gym31 G1)
        pay = WrapperSpec("PayEndDistance", "neurovm.sim.env:PayEndDistance", {})
        gymnasium.register(id=ENV_ID, entry_point="neurovm.sim.env:PoppyBlocksEnv",
                           additional_wrappers=(pay,))


_register()


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'neurovm.sim' has no attribute {name!r}")
    return getattr(importlib.import_module(f"neurovm.sim.{module}"), name)


def __dir__() -> list[str]:
    return sorted(__all__)
