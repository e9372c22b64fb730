"""The symbolic world: pose parsing, pick and place, every error case, and conservation."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from neurovm.blocks.problem import Problem, sample_problem, symbolic_distance
from neurovm.blocks.symbolic_world import (
    REST,
    SymbolicWorld,
    WorldError,
    all_poses,
    parse_pose,
    pose_symbol,
)
from neurovm.errors import NeurovmError

# The paper's running example: t0: b0 b2 b4, t2: b3, t4: b1 -> goal b0 b4 | b1 | b2 b3.
EXAMPLE = Problem(
    start=(("b0", "b2", "b4"), (), ("b3",), (), ("b1",), (), ()),
    goal=(("b0", "b4"), ("b1",), (), ("b2", "b3"), (), (), ()),
)


def move(src: tuple[int, int], dst: tuple[int, int], max_height: int = 3) -> list[str]:
    """The poses of one pick and place as the restacking program emits them (po, to, tc, pc)."""
    (k, h), (j, g) = src, dst
    return [
        f"to{k}_{max_height}",
        f"to{k}_{h}",
        f"tc{k}_{h}",
        f"tc{k}_{max_height}",
        f"tc{j}_{max_height}",
        f"tc{j}_{g}",
        f"to{j}_{g}",
        f"to{j}_{max_height}",
    ]


def holding_b1() -> SymbolicWorld:
    """The example world with b1 (t4 level 0) in the gripper, perched above t4."""
    world = SymbolicWorld(EXAMPLE)
    assert world.apply_all(["to4_3", "to4_0", "tc4_0", "tc4_3"]) == []
    assert world.holding == "b1"
    return world


# --------------------------------------------------------------------------- pose symbols


def test_pose_symbols_parse():
    assert parse_pose("to3_2", 7, 3) == (3, 2, False)
    assert parse_pose("tc0_0", 7, 3) == (0, 0, True)
    assert parse_pose("tc6_3", 7, 3) == (6, 3, True)  # the perch of the last base
    assert parse_pose("to12_10", 13, 10) == (12, 10, False)
    assert parse_pose(REST, 7, 3) is None
    assert pose_symbol(4, 1, closed=True) == "tc4_1"
    assert pose_symbol(4, 1, closed=False) == "to4_1"


@pytest.mark.parametrize(
    "pose",
    [
        "po0_0",
        "pc1_1",
        "to0",
        "to_0",
        "tc-1_0",
        "to01_0",
        "to0_01",
        "TO0_0",
        " to0_0",
        "to0_0 ",
        "",
        "Rest",
        "nil",
        "to7_0",
        "tc0_4",
        None,
        3,
    ],
)
def test_unknown_pose_symbols_are_program_bugs(pose):
    with pytest.raises(ValueError) as info:
        parse_pose(pose, 7, 3)
    assert not isinstance(info.value, NeurovmError)
    world = SymbolicWorld(EXAMPLE)
    with pytest.raises(ValueError):
        world.apply(pose)
    assert world.steps == 0  # a rejected symbol is not a step


def test_all_poses_lists_every_symbol_once():
    poses = all_poses(7, 3)
    assert len(poses) == 1 + 7 * 4 * 2
    assert len(set(poses)) == len(poses)
    assert {parse_pose(p, 7, 3) for p in poses} == {None} | {
        (k, h, c) for k in range(7) for h in range(4) for c in (False, True)
    }


# --------------------------------------------------------------------------- clean motion


def test_a_new_world_is_the_start_state_with_an_open_empty_gripper():
    world = SymbolicWorld(EXAMPLE)
    assert world.towers() == [["b0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []]
    assert world.holding is None and not world.gripper_closed
    assert world.steps == 0 and world.errors == [] and world.lost == []
    assert world.symbolic_distance() == symbolic_distance(EXAMPLE.goal, EXAMPLE.start) == 2


def test_one_pick_and_place():
    world = SymbolicWorld(EXAMPLE)
    assert world.apply_all(move((0, 2), (1, 0))) == []
    assert world.towers() == [["b0", "b2"], ["b4"], ["b3"], [], ["b1"], [], []]
    assert world.holding is None and not world.gripper_closed
    assert world.steps == 8


def test_grasp_and_release_happen_only_when_the_gripper_state_changes():
    world = SymbolicWorld(EXAMPLE)
    # Open-gripper transit past blocks, and rest, change nothing.
    for pose in ["to0_0", "to0_2", "to2_0", REST, "to6_3"]:
        assert world.apply(pose) is None
    assert world.towers() == [list(t) for t in EXAMPLE.start]
    world.apply("tc0_2")  # grasp b4
    # Closed-gripper transit carries b4; passing over b3's place picks nothing more.
    for pose in ["tc0_3", "tc2_0", REST, "tc5_1"]:
        assert world.apply(pose) is None
        assert world.holding == "b4" and world.gripper_closed
    assert world.towers()[2] == ["b3"]
    world.apply("to2_1")  # release on b3
    assert world.towers()[2] == ["b3", "b4"] and world.holding is None
    assert world.errors == []


def test_rest_keeps_the_gripper_state():
    world = holding_b1()
    world.apply(REST)
    assert world.gripper_closed and world.holding == "b1"
    world.apply("tc3_0")  # still closed: transit, nothing released
    assert world.holding == "b1"


def test_the_restacking_procedure_solves_the_paper_example():
    # Unstack every tower top-down to the leftmost free base (paper Figure 6), then stack the
    # goal towers on bases t0, t1, ... bottom-up. Positions worked out by hand.
    world = SymbolicWorld(EXAMPLE)
    unstack = [
        ((0, 2), (1, 0)),  # b4 -> t1
        ((0, 1), (3, 0)),  # b2 -> t3
        # t0 holds b0 alone, t1 b4, t2 b3, t3 b2, t4 b1: every block on the ground.
    ]
    stack = [
        ((1, 0), (0, 1)),  # goal tower b0 b4: b4 onto b0
        ((2, 0), (3, 1)),  # goal tower b2 b3: b3 onto b2
    ]
    for src, dst in unstack:
        assert world.apply_all(move(src, dst)) == []
    assert world.towers() == [["b0"], ["b4"], ["b3"], ["b2"], ["b1"], [], []]
    for src, dst in stack:
        assert world.apply_all(move(src, dst)) == []
    assert world.towers() == [["b0", "b4"], [], [], ["b2", "b3"], ["b1"], [], []]
    assert world.symbolic_distance() == 0
    assert world.errors == [] and world.steps == 8 * 4


def test_towers_and_errors_are_copies():
    world = SymbolicWorld(EXAMPLE)
    world.towers()[0].clear()
    world.errors.append("x")  # type: ignore[arg-type]
    world.lost.append("b0")
    assert world.towers()[0] == ["b0", "b2", "b4"]
    assert world.errors == [] and world.lost == []


# --------------------------------------------------------------------------- errors


def only_error(world: SymbolicWorld) -> WorldError:
    assert len(world.errors) == 1
    return world.errors[0]


def test_picked_from_an_empty_place():
    world = SymbolicWorld(EXAMPLE)
    error = world.apply("tc3_0")  # t3 is empty
    assert error == only_error(world)
    assert error.step == 0 and error.pose == "tc3_0"
    assert error.message.startswith("picked from an empty place")
    assert world.gripper_closed and world.holding is None
    assert world.apply("to3_0") is None  # opening an empty gripper is harmless
    assert world.towers() == [list(t) for t in EXAMPLE.start]


def test_picked_above_the_top_of_a_tower_is_an_empty_place():
    world = SymbolicWorld(EXAMPLE)
    world.apply("tc2_1")  # t2 holds only b3, at level 0
    assert only_error(world).message.startswith("picked from an empty place: t2 level 1")
    assert world.holding is None


def test_picked_a_block_that_is_not_on_top():
    world = SymbolicWorld(EXAMPLE)
    world.apply("to0_0")
    error = world.apply("tc0_0")
    assert error is not None and error.step == 1
    assert error.message == "picked a block that is not on top: b0 at t0 level 0 is under b2"
    assert world.holding is None
    assert world.towers()[0] == ["b0", "b2", "b4"]


def test_closing_on_air_at_the_perch_is_legal():
    world = SymbolicWorld(EXAMPLE)
    assert world.apply("tc0_3") is None
    assert world.gripper_closed and world.holding is None and world.errors == []


def test_placed_on_a_gap_falls_to_the_top_of_the_tower():
    world = holding_b1()
    error = world.apply("to3_2")  # t3 is empty
    assert error is not None and error.step == 4
    assert error.message.startswith("placed b1 on a gap")
    assert error.message.endswith("it fell to level 0")
    assert world.towers()[3] == ["b1"] and world.holding is None and world.lost == []


def test_dropped_in_the_air_falls_to_the_top_of_the_tower():
    world = holding_b1()
    error = world.apply("to2_3")  # perch above t2, which holds b3
    assert error is not None
    assert error.message == "dropped b1 in the air above t2; it fell to level 1"
    assert world.towers()[2] == ["b3", "b1"]


def test_placed_on_an_occupied_place_loses_the_block():
    world = holding_b1()
    error = world.apply("to0_1")  # b2 is there
    assert error is not None
    assert error.message == "placed b1 on an occupied place: t0 level 1 holds b2; the block is lost"
    assert world.lost == ["b1"] and world.holding is None
    assert all("b1" not in tower for tower in world.towers())
    assert world.towers()[0] == ["b0", "b2", "b4"]


def test_placed_above_max_height_loses_the_block():
    world = holding_b1()
    error = world.apply("to0_3")  # t0 is full: b0 b2 b4
    assert error is not None
    assert error.message == "placed b1 above max_height 3 on full tower t0; the block is lost"
    assert world.lost == ["b1"]
    assert world.towers()[0] == ["b0", "b2", "b4"]


def test_the_world_goes_on_after_errors_and_numbers_them():
    world = SymbolicWorld(EXAMPLE)
    poses = ["tc5_0", "to5_0"] + move((0, 2), (1, 0)) + ["tc0_0", "to0_0"]
    errors = world.apply_all(poses)
    assert [e.step for e in errors] == [0, 10]
    assert [e.message.split(":")[0] for e in errors] == [
        "picked from an empty place",
        "picked a block that is not on top",
    ]
    assert world.errors == errors
    assert world.towers()[:2] == [["b0", "b2"], ["b4"]]  # the clean move in between happened
    assert str(errors[0]).startswith("step 0 (tc5_0): picked from an empty place")


def test_a_lost_block_counts_against_the_goal():
    goal = EXAMPLE.goal
    solved = Problem(start=goal, goal=goal)
    world = SymbolicWorld(solved)
    assert world.symbolic_distance() == 0
    # Take b3 off b2, then lose it on the occupied t0 level 0: the goal pair (b2, b3) is gone.
    world.apply_all(["to3_1", "tc3_1", "tc0_0", "to0_0"])
    assert world.lost == ["b3"]
    assert world.symbolic_distance() == 1


def test_errors_are_frozen_records():
    error = WorldError(3, "to0_0", "picked from an empty place")
    with pytest.raises(AttributeError):
        error.step = 4  # type: ignore[misc]


# --------------------------------------------------------------------------- invariants


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), num_blocks=st.integers(2, 7), data=st.data())
def test_random_motion_conserves_blocks(seed, num_blocks, data):
    import numpy as np

    problem = sample_problem(np.random.default_rng(seed), num_blocks)
    poses = data.draw(
        st.lists(st.sampled_from(all_poses(problem.bases, problem.max_height)), max_size=60)
    )
    world = SymbolicWorld(problem)
    errors = world.apply_all(poses)
    assert world.steps == len(poses)
    assert world.errors == errors
    assert all(0 <= e.step < len(poses) and e.pose == poses[e.step] for e in errors)
    in_towers = [name for tower in world.towers() for name in tower]
    held = [world.holding] if world.holding is not None else []
    everywhere = in_towers + held + world.lost
    assert sorted(everywhere) == sorted(problem.blocks)  # each block exactly once
    assert all(len(tower) <= problem.max_height for tower in world.towers())
    assert world.holding is None or world.gripper_closed
