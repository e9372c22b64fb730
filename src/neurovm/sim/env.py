"""A Gymnasium environment around :class:`~neurovm.sim.world.World`: restack blocks by joint targets.

Registered as ``neurovm/PoppyBlocks-v0`` (``gymnasium.make("neurovm/PoppyBlocks-v0")``
after ``import neurovm.sim``). One episode is one random problem (paper §3.4 sampler); one
step is one motion (paper §3.5: a joint command held until its interpolation ends).

- action: the joint target m1..m6, Box(-pi, pi, [6]) radians.
- observation: Dict with
    ``joints``  Box(-pi, pi, [6]): current joint angles, wrapped;
    ``towers``  MultiDiscrete [num_bases, num_blocks]: the towers read from the cube
                positions, entry (k, h) = n + 1 for block bn at level h of base k, 0 empty;
    ``goal``    the goal towers in the same encoding (constant over an episode).
  ``num_blocks`` levels per base make the encoding lossless: no reading is taller.
- reward: minus the movement penalty of the motion (eqs. 11-12); at the end of the episode
  minus the symbolic distance (§3.4) is added (the paper's eq. 14 in spirit), once.
- terminated: the symbolic distance reached 0 with no cube touching the arm (eq. 10 counts a
  cube carried over its goal as on top of it: an episode does not end while the gripper
  holds one, gym31 G5); truncated: ``max_motions`` motions made, not terminated.
  ``gymnasium.make(ENV_ID, max_episode_steps=n)`` (gymnasium's TimeLimit) truncates after n
  motions and pays the end distance too: the registered id adds :class:`PayEndDistance`
  outside the TimeLimit. A TimeLimit of one's own around the bare env needs
  ``PayEndDistance(TimeLimit(env, n))`` for that; ``max_motions=n`` alone does the same.
- after an episode ended (terminated or truncated), ``step()`` raises NeurovmError until
  ``reset()``: the world is not simulated further and nothing is paid twice.
- info: ``movement_penalty``, ``symbolic_distance``, ``physics_steps``, ``reward_movement``,
  ``reward_symbolic`` (the two reward terms), and ``problem`` (JSON) after reset.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from neurovm import limits
from neurovm.blocks.vocabulary import MAX_HEIGHT, NUM_JOINTS
from neurovm.blocks.vocabulary import checked_block_number as block_number
from neurovm.errors import NeurovmError
from neurovm.sim.world import World


def encode_towers(towers: Any, num_bases: int, levels: int) -> np.ndarray:
    """Towers -> [num_bases, levels] int64, entry n + 1 for block bn, 0 for empty (levels
    past ``levels`` left out)."""
    from neurovm.blocks.distance import towers_arg
    from neurovm.trace import checked_count

    num_bases, levels = checked_count(num_bases, "num_bases", 1), checked_count(levels, "levels")
    towers = towers_arg(towers, "towers")
    if len(towers) > num_bases:  # (fuzz26 A16: numpy's IndexError)
        raise ValueError(f"towers: {len(towers)} towers for {num_bases} bases")
    grid = np.zeros((num_bases, levels), dtype=np.int64)
    seen: set[int] = set()
    for k, tower in enumerate(towers):
        for h, name in enumerate(tower):
            if (n := block_number(name)) in seen:  # (sim30 A11: encoded twice)
                raise ValueError(f"towers: block {name} appears twice")
            seen.add(n)
            if h < levels:
                grid[k, h] = n + 1
    return grid


class PoppyBlocksEnv(gymnasium.Env):
    """Restack ``num_blocks`` cubes on ``num_bases`` bases with the Poppy Ergo Jr.

    Args:
        num_blocks: cubes per problem (5 in the paper's training runs).
        num_bases: tower bases (5 in training, 7 in validation).
        max_height: cubes per tower at most, in sampled problems.
        max_motions: motions per episode before truncation.
        render_mode: None or ``"rgb_array"``.
        fast: the World's speed-ups (see :class:`World`).
        render_size: (width, height) of rendered frames in pixels.

    ``reset(options={"problem": Problem})`` runs a given problem instead of sampling one.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        num_blocks: int = 5,
        num_bases: int = 5,
        max_height: int = MAX_HEIGHT,
        max_motions: int = 64,
        render_mode: str | None = None,
        *,
        fast: bool = True,
        render_size: tuple[int, int] = (320, 240),
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise NeurovmError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        from neurovm.trace import checked_bool, checked_count

        fast = checked_bool(fast, "fast")  # (fuzz21 C4: "no" was taken as True)

        for value, name in ((num_blocks, "num_blocks"), (num_bases, "num_bases"),
                            (max_height, "max_height")):
            checked_count(value, name)  # an int (fuzz18 B4: '3' and 1.5 failed inside or ran)
        checked_count(max_motions, "max_motions", 1)  # (fuzz22 C3: -1 and 0 said it apart)
        if not limits.MIN_SIM_BASES <= num_bases <= limits.MAX_BASES:  # (fuzz20 B2: before
            raise ValueError(f"num_bases must be from {limits.MIN_SIM_BASES} to "  # a grid of
                             f"{limits.MAX_BASES}, got {num_bases}")  # 10**9 blocks is made)
        # (fuzz21 B1: the world holds SIM_MAX_HEIGHT cubes a base, not --sim none's 6)
        top = limits.SIM_MAX_HEIGHT
        if not 2 <= max_height <= top or not 2 <= num_blocks <= num_bases * max_height:
            # (prob29 F3: 1 block or towers of 1 were taken, and every reset() that samples
            # refused them: such a problem is always solved already)
            raise ValueError(f"num_blocks {num_blocks} does not fit on {num_bases} bases of "
                             f"max_height {max_height} (2 to {num_bases * min(max_height, top)} "
                             f"blocks, max_height 2 to {top} in the PyBullet world: with one "
                             "block, or towers of one, every problem is already solved)")
        self.num_blocks = num_blocks
        self.num_bases = num_bases
        self.max_height = max_height
        self.max_motions = max_motions
        self.render_mode = render_mode
        if not (isinstance(render_size, (tuple, list, np.ndarray)) and len(render_size) == 2):
            raise TypeError(f"render_size must be (width, height), got {render_size!r:.40}")
        from neurovm.sim.render import checked_side

        # (as render --width/--height; fuzz19 B1: 100000 segfaulted)
        self.render_size = (checked_side(render_size[0], "render_size width"),
                            checked_side(render_size[1], "render_size height"))
        self.action_space = spaces.Box(-math.pi, math.pi, shape=(NUM_JOINTS,), dtype=np.float32)
        grid = np.full((num_bases, num_blocks), num_blocks + 1, dtype=np.int64)
        self.observation_space = spaces.Dict(
            {
                "joints": spaces.Box(-math.pi, math.pi, shape=(NUM_JOINTS,), dtype=np.float32),
                "towers": spaces.MultiDiscrete(grid),
                "goal": spaces.MultiDiscrete(grid),
            }
        )
        self._world = World(num_bases, fast=fast)
        self._problem: Any = None
        self._goal_grid = np.zeros((num_bases, num_blocks), dtype=np.int64)
        self._motions = 0
        self._ended = False

    @property
    def episode_ended(self) -> bool:
        """Whether the episode ended (terminated or truncated) since the last reset."""
        return self._ended

    def end_episode(self) -> float:
        """End the episode now (a time limit outside the env); the reward term it pays.

        Returns minus the symbolic distance now, or 0.0 if the episode had already ended
        (its end term was paid then); afterwards step() raises until reset().
        """
        self._check_open()
        if self._problem is None:
            raise NeurovmError("call reset() before end_episode()")
        if self._ended:
            return 0.0
        self._ended = True
        return -float(self._distance())

    @property
    def world(self) -> World:
        """The simulation (for scripted control and pictures)."""
        return self._world

    @property
    def problem(self) -> Any:
        """The current :class:`~neurovm.blocks.problem.Problem`."""
        return self._problem

    def _observation(self) -> dict[str, np.ndarray]:
        joints = np.array([math.remainder(a, 2 * math.pi) for a in self._world.joint_angles()])
        joints = np.clip(joints.astype(np.float32), -np.float32(math.pi), np.float32(math.pi))
        towers = encode_towers(self._world.towers(), self.num_bases, self.num_blocks)
        return {"joints": joints, "towers": towers, "goal": self._goal_grid.copy()}

    def _distance(self) -> int:
        from neurovm.blocks.problem import pairs_of_relation, symbolic_distance_of_pairs

        # eq. 10 pairs: reading whole towers first would add a false pair where two chains
        # end up stacked at one base
        return symbolic_distance_of_pairs(self._problem.goal,
                                          pairs_of_relation(self._world.on_top()))

    def _check_open(self) -> None:
        if self._world.closed:  # (gym31 G4: "this World is closed", of a World never made)
            raise NeurovmError("this PoppyBlocksEnv is closed; make a new one")

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._check_open()
        if seed is not None:  # (a Python int for gymnasium, fuzz23 C5; in range, fuzz25 C4)
            from neurovm.trace import checked_seed

            seed = checked_seed(seed)
        super().reset(seed=seed)
        from neurovm.blocks.problem import Problem, sample_problem

        if options is not None and not isinstance(options, dict):  # (fuzz19 C1)
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        if unknown := sorted(map(repr, set(options or {}) - {"problem"})):  # (fuzz21 C4)
            raise ValueError(f"options: unknown key {unknown[0]} (the env takes 'problem')")
        problem = (options or {}).get("problem")
        if problem is None:
            problem = sample_problem(
                self.np_random, self.num_blocks, self.num_bases, self.max_height
            )
        elif not isinstance(problem, Problem):
            raise NeurovmError(f"options['problem'] must be a Problem, got {type(problem)}")
        tall = max(map(len, (*problem.start, *problem.goal)))  # (fuzz23 C5: a taller one was
        if (problem.bases != self.num_bases or problem.num_blocks > self.num_blocks  # taken;
                or tall > self.max_height):  # fuzz25 C3: its towers count, not its field)
            raise NeurovmError(
                f"problem has {problem.bases} bases, {problem.num_blocks} blocks and towers "
                f"of up to {tall}; this env takes {self.num_bases} bases, at most "
                f"{self.num_blocks} blocks and towers of up to {self.max_height}"
            )
        self._problem = problem
        self._goal_grid = encode_towers(problem.goal, self.num_bases, self.num_blocks)
        self._world.reset(problem.start)
        self._motions = 0
        self._ended = False
        info = {"problem": problem.to_json(), "symbolic_distance": self._distance()}
        return self._observation(), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._check_open()
        if self._problem is None:
            raise NeurovmError("call reset() before step()")
        if self._ended:  # (gym31 G2: it simulated on and paid the end distance again)
            raise NeurovmError("the episode has ended (terminated or truncated): call reset() "
                               "before step()")
        from neurovm.sim.motion import angle_array

        # (fuzz20 C5: "123456" was read as a number; fuzz23 C5: ["0"] * 6 and complex were
        # taken, and None said "got nan"; fuzz18 B4: numpy's "could not convert string";
        # api35 X5: a torch action that requires grad failed in torch)
        target = angle_array(action, "action")
        if target is None:
            raise TypeError(f"action must be {NUM_JOINTS} joint angles (numbers), got "
                            f"{type(action).__name__}")
        if np.isinf(target).any():  # (fuzz19 C1: clipped to +-pi, where NaN was refused)
            raise NeurovmError(f"a joint target must be {NUM_JOINTS} finite angles in radians, "
                               f"got {action!r:.80}")
        target = np.clip(target, -math.pi, math.pi)
        motion = self._world.move_to(target)
        self._motions += 1
        distance = self._distance()
        terminated = distance == 0 and not self._world.cubes_touching_arm()
        truncated = not terminated and self._motions >= self.max_motions
        reward_movement = -motion.movement_penalty
        self._ended = terminated or truncated
        reward_symbolic = -float(distance) if self._ended else 0.0
        info = {
            "movement_penalty": motion.movement_penalty,
            "symbolic_distance": distance,
            "physics_steps": motion.steps,
            "reward_movement": reward_movement,
            "reward_symbolic": reward_symbolic,
        }
        reward = reward_movement + reward_symbolic
        return self._observation(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        self._check_open()
        from neurovm.sim.render import render_still

        width, height = self.render_size
        return render_still(self._world, width, height)

    def close(self) -> None:
        self._world.close()

    def __reduce_ex__(self, protocol: object) -> object:  # (fuzz26 A4: as a World)
        raise TypeError("a PoppyBlocksEnv holds a PyBullet client and cannot be copied or "
                        "pickled: make a new one (in each process; gymnasium's vector envs "
                        "take a function that makes it)")


class PayEndDistance(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Pays a PoppyBlocksEnv's end distance when a wrapper inside this one truncates.

    gymnasium's TimeLimit ends an episode the env does not know has ended, so the env's
    end-of-episode term (minus the symbolic distance) would go unpaid (gym31 G1). Outside the
    TimeLimit this wrapper ends the env's episode at that step (:meth:`PoppyBlocksEnv.
    end_episode`), adds the term to the reward and sets ``info["reward_symbolic"]``.
    ``gymnasium.make`` of the registered id puts it there.
    """

    def __init__(self, env: gymnasium.Env) -> None:
        inner = getattr(env, "unwrapped", env)  # (api35 X12: None was "no attribute 'unwrapped'")
        if not isinstance(inner, PoppyBlocksEnv):
            raise TypeError(f"PayEndDistance wraps a PoppyBlocksEnv, got {type(inner).__name__}")
        gymnasium.utils.RecordConstructorArgs.__init__(self)
        gymnasium.Wrapper.__init__(self, env)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        inner = self.env.unwrapped
        if (terminated or truncated) and not inner.episode_ended:
            term = inner.end_episode()
            reward = float(reward) + term
            info = {**info, "reward_symbolic": term}
        return obs, reward, terminated, truncated, info
