"""The Gymnasium env: API conformance, determinism, reward terms, a scripted solve."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pybullet  # noqa: F401  (a core dependency: missing is a failure, not a skip)
import pytest
from gymnasium.utils.env_checker import check_env

from neurovm.blocks.problem import Problem
from neurovm.errors import NeurovmError
from neurovm.sim import ENV_ID, ik
from neurovm.sim.env import PoppyBlocksEnv, encode_towers

pytestmark = pytest.mark.sim

BASES = 5
# b1 from base 1 onto b0: one on-top pair to make.
PROBLEM = Problem(
    bases=BASES,
    max_height=3,
    start=(("b0",), ("b1",), (), (), ()),
    goal=(("b0", "b1"), (), (), (), ()),
)
SCRIPT = ["to1_3", "to1_0", "tc1_0", "tc1_3", "tc0_3", "tc0_1", "to0_1", "to0_3"]


@pytest.fixture(scope="module")
def poses(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    mp = pytest.MonkeyPatch()
    mp.setenv("NEUROVM_CACHE", str(tmp_path_factory.mktemp("ik-cache")))
    ik._cached_table.cache_clear()
    try:
        yield ik.pose_table(BASES)
    finally:
        ik._cached_table.cache_clear()
        mp.undo()


# the actions are joint angles in radians (the paper's policy acts on joint commands), so the
# checker's advice to normalise Box actions to [-1, 1] is declined on purpose
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
@pytest.mark.filterwarnings("error::UserWarning")
def test_check_env_passes() -> None:
    # made through the registry, so the checker also tries the other render modes via the spec
    env = gymnasium.make(ENV_ID, render_mode="rgb_array")
    try:
        check_env(env.unwrapped, skip_render_check=False)
    finally:
        env.close()


def test_registered_id_makes_the_env() -> None:
    env = gymnasium.make(ENV_ID, num_blocks=3, max_motions=4)
    try:
        assert isinstance(env.unwrapped, PoppyBlocksEnv)
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        assert info["symbolic_distance"] > 0  # the sampler never returns a solved problem
    finally:
        env.close()


def test_observation_encodes_towers_and_goal() -> None:
    env = PoppyBlocksEnv(num_blocks=3)
    try:
        obs, info = env.reset(seed=1, options={"problem": PROBLEM})
        expected = np.zeros((BASES, 3), dtype=np.int64)
        expected[0, 0], expected[1, 0] = 1, 2  # b0 at (0, 0), b1 at (1, 0)
        np.testing.assert_array_equal(obs["towers"], expected)
        goal = np.zeros((BASES, 3), dtype=np.int64)
        goal[0, :2] = [1, 2]
        np.testing.assert_array_equal(obs["goal"], goal)
        np.testing.assert_array_equal(obs["joints"], np.zeros(6, dtype=np.float32))
        assert info["symbolic_distance"] == 1
        assert info["problem"] == PROBLEM.to_json()
        np.testing.assert_array_equal(encode_towers(PROBLEM.goal, BASES, 3), goal)
    finally:
        env.close()


def test_same_seed_same_episode() -> None:
    def episode(seed: int) -> list:
        env = PoppyBlocksEnv(num_blocks=4, max_motions=3)
        try:
            env.action_space.seed(seed)
            obs, info = env.reset(seed=seed)
            out = [info["problem"], obs]
            for _ in range(3):
                out.append(env.step(env.action_space.sample())[:4])
            return out
        finally:
            env.close()

    first, second = episode(7), episode(7)
    assert first[0] == second[0]
    for a, b in zip(first[1:], second[1:]):
        assert repr(a) == repr(b)  # observations (arrays), rewards, flags: bit for bit
    assert episode(8)[0] != first[0]


def test_scripted_solve_terminates_without_symbolic_penalty(
    poses: dict[str, np.ndarray],
) -> None:
    env = PoppyBlocksEnv(num_blocks=2, num_bases=BASES)
    try:
        env.reset(seed=0, options={"problem": PROBLEM})
        for count, symbol in enumerate(SCRIPT, start=1):
            obs, reward, terminated, truncated, info = env.step(poses[symbol])
            assert reward == pytest.approx(info["reward_movement"] + info["reward_symbolic"])
            assert info["reward_movement"] == -info["movement_penalty"] <= 0
            if terminated:
                break
        assert terminated and not truncated
        # Eq. 10 has no height limit: b1 counts as on b0 as soon as it is carried over it.
        assert count >= SCRIPT.index("tc0_3") + 1
        assert info["symbolic_distance"] == 0 and info["reward_symbolic"] == 0.0
        assert obs["towers"][0, 1] == 2  # b1 reads as standing on b0
    finally:
        env.close()


def test_truncation_adds_the_symbolic_distance(poses: dict[str, np.ndarray]) -> None:
    env = PoppyBlocksEnv(num_blocks=2, num_bases=BASES, max_motions=2)
    try:
        env.reset(seed=0, options={"problem": PROBLEM})
        *_, terminated, truncated, info = env.step(poses["to3_3"])
        assert not terminated and not truncated and info["reward_symbolic"] == 0.0
        _, reward, terminated, truncated, info = env.step(poses["rest"])
        assert truncated and not terminated
        assert info["reward_symbolic"] == -1.0
        assert reward == pytest.approx(-info["movement_penalty"] - 1.0)
    finally:
        env.close()


def test_render_and_bad_arguments() -> None:
    env = PoppyBlocksEnv(num_blocks=2, render_mode="rgb_array", render_size=(64, 48))
    try:
        with pytest.raises(NeurovmError):
            env.step(np.zeros(6))  # before reset
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
        with pytest.raises(NeurovmError):
            env.reset(
                options={
                    "problem": Problem(
                        bases=7, start=PROBLEM.start + ((), ()), goal=PROBLEM.goal + ((), ())
                    )
                }
            )
    finally:
        env.close()
    with pytest.raises(NeurovmError):
        PoppyBlocksEnv(render_mode="human")


def test_the_env_refuses_sizes_and_actions_of_the_wrong_type():
    """fuzz18 B4: num_blocks='3' failed building the observation space, max_motions='5' in a
    comparison, max_motions=1.5 ran (truncated after 2 motions), step('abc') in numpy."""
    from neurovm.sim.env import PoppyBlocksEnv

    for kw, name in (({"num_blocks": "3"}, "num_blocks"), ({"max_motions": "5"}, "max_motions"),
                     ({"max_motions": 1.5}, "max_motions"), ({"num_bases": True}, "num_bases")):
        with pytest.raises(TypeError, match=f"{name} must be an integer"):
            PoppyBlocksEnv(**{"num_blocks": 3, "num_bases": 3, **kw})
    env = PoppyBlocksEnv(num_blocks=3, num_bases=3)
    try:
        env.reset(seed=0)
        with pytest.raises(TypeError, match="action must be 6 joint angles"):
            env.step("abc")
    finally:
        env.close()


def test_the_env_bounds_its_frames_and_refuses_options_and_infinite_targets():
    """fuzz19 B1: render_size (100000, 100000) crashed PyBullet (a segfault), 6000 x 6000 took
    39 s and 1.4 GB: bounded as render --width/--height (2048 a side). fuzz19 C1: options=[1]
    failed on `.get`, and an infinite target was clipped to +-pi where NaN was refused."""
    from neurovm.errors import NeurovmError
    from neurovm.sim.env import PoppyBlocksEnv

    for size, err, needle in (((100000, 100000), ValueError, "render_size width must be at most 2048"),
                              ((64, 2049), ValueError, "render_size height must be at most 2048"),
                              ("ab", TypeError, "render_size must be"),
                              ((2.5, 3), TypeError, "render_size width must be an integer"),
                              ((64, 0), ValueError, "render_size height must be at least 1")):
        with pytest.raises(err, match=needle):
            PoppyBlocksEnv(num_blocks=2, num_bases=2, render_mode="rgb_array", render_size=size)
    for kw, needle in (({"num_blocks": 5, "num_bases": 3, "max_height": 6},  # (fuzz21 B1:
                        "max_height 2 to 3 in the PyBullet world"),  # reset refused 12 of 60)
                       ({"num_blocks": 7, "num_bases": 2, "max_height": 3}, "2 to 6 blocks"),
                       # (prob29 F3: one block, or towers of one, and every reset refused)
                       ({"num_blocks": 1, "num_bases": 2}, ("num_blocks 1 does not fit.*"
                        "every problem is already solved")),
                       ({"num_blocks": 2, "num_bases": 2, "max_height": 1}, "max_height 2 to 3"),
                       ({"num_blocks": 10**9, "num_bases": 5}, "num_blocks 1000000000 does not fit"),
                       ({"num_blocks": 3, "num_bases": 100000}, "num_bases must be from 2 to 10"),
                       ({"num_blocks": 0, "num_bases": 3}, "num_blocks 0 does not fit"),
                       ({"max_motions": 0}, "max_motions must be at least 1, got 0"),  # (fuzz22
                       ({"max_motions": -1}, "max_motions must be at least 1, got -1")):  # C3)
        with pytest.raises(ValueError, match=needle):  # (fuzz20 B2: a 37 GiB grid first)
            PoppyBlocksEnv(**kw)
    PoppyBlocksEnv(num_blocks=2, num_bases=2, render_size=np.array([64, 48])).close()  # (C5)
    with pytest.raises(TypeError, match="fast must be True or False"):
        PoppyBlocksEnv(num_blocks=2, num_bases=2, fast="no")
    env = PoppyBlocksEnv(num_blocks=2, num_bases=2, render_mode="rgb_array", render_size=[2048, 16])
    try:
        with pytest.raises(TypeError, match="options must be a dict or None, got list"):
            env.reset(seed=0, options=[1])
        with pytest.raises(ValueError, match="unknown key 'problme'"):  # (fuzz21 C4: a typo
            env.reset(seed=0, options={"problme": None})  # ran a random problem)
        env.reset(seed=0)
        assert env.render().shape == (16, 2048, 3)
        with pytest.raises(TypeError, match="action must be 6 joint angles"):  # (fuzz20 C5)
            env.step("123456")
        for bad in ([math.inf] * 6, [0, 0, -math.inf, 0, 0, 0]):
            with pytest.raises(NeurovmError, match="a joint target must be 6 finite angles"):
                env.step(bad)
        for bad in (["0"] * 6, np.zeros(6, complex), None, [True] * 6):  # (fuzz23 C5: the
            with pytest.raises(TypeError, match="action must be 6 joint angles"):  # first two
                env.step(bad)  # were taken, None "got nan")
        _, _, _, _, info = env.step([4.0, 0, 0, 0, 0, 0])  # a finite one out of range: clipped
        assert info["physics_steps"] > 0
        _, info = env.reset(seed=np.int64(3))  # (fuzz23 C5: gymnasium's "python integer")
        assert info == env.reset(seed=3)[1]
    finally:
        env.close()
    from neurovm.blocks.problem import Problem

    tall = Problem(3, 3, (("b0", "b1", "b2"), (), ()), ((), (), ("b2", "b1", "b0")))
    with (PoppyBlocksEnv(num_blocks=3, num_bases=3, max_height=2) as low,
          pytest.raises(NeurovmError, match="towers of up to 3; this env takes .* up to 2")):
        low.reset(seed=0, options={"problem": tall})

