"""Episodes: a machine (RVM or NVM) in closed loop with a world, the one path every caller takes.

An episode has two sides, each one function; solve, validate, train, evaluate, explain and
the benchmarks compose them:

- the machine side (:mod:`neurovm.episode.machine`)::

      machine_commands(problems, machine, *, sim, weights=None, grad=False, ...) -> MachineRun
      MachineRun.commands[i]: Commands(joints [T, 6], ticks [T], poses [T], means [T, 6] | None)
      MachineRun.result(i):   RunResult (final registers, memories, trace)

  problems + weights -> joint commands, batched over problems (the NVM runs them as one
  batch; the RVM one by one, without torch);

- the world side (:mod:`neurovm.episode.rollout`)::

      rollout(world, problem, joints [T, 6], *, noise=None, trajectory=False, frames=False,
              cubes=False, recorder=None, world_seed=None)
          -> Rollout(penalties [T], pairs (eq. 10), final, physics_steps, trajectory, recording,
                     motion_steps [T + 1], cube_path [S + 1, n, 3], cube_names)
      rollouts(problem, joints, noise [K, T, 6], *, setting=DEFAULT_WORLD,
               world_seeds=None [1 + K]) -> Rollouts     # noiseless + K noisy episodes
      run_rollouts(problems, joints, noise, workers=..., setting=..., world_seeds=[P][1 + K])

  world + commands (+ exploration noise) -> per-motion penalties, the final eq. 10 pairs
  (the symbolic distance, paper §3.4), physics steps, and on request the gripper trajectory
  and frames;

- :func:`solve`: both sides for one problem, in the symbolic world (``sim="none"``) or in
  PyBullet, as :class:`EpisodeResult`.

Importing this package needs neither torch nor PyBullet: the RVM in the symbolic world
runs without them.
"""

from neurovm.episode.machine import (
    DEFAULT_MAX_TICKS,
    MACHINES,
    SIMS,
    Commands,
    MachineRun,
    commands_of,
    compiled_restack,
    ik_table,
    machine_commands,
    restack_nvm,
    run_machine,
)
from neurovm.episode.rollout import (
    Rollout,
    Rollouts,
    final_pairs,
    process_world,
    rollout,
    rollouts,
    run_rollouts,
)
from neurovm.episode.solve import EpisodeResult, solve

__all__ = [
    "DEFAULT_MAX_TICKS",
    "MACHINES",
    "SIMS",
    "Commands",
    "EpisodeResult",
    "MachineRun",
    "Rollout",
    "Rollouts",
    "commands_of",
    "compiled_restack",
    "final_pairs",
    "ik_table",
    "machine_commands",
    "process_world",
    "restack_nvm",
    "rollout",
    "rollouts",
    "run_machine",
    "run_rollouts",
    "solve",
]
