"""Blocks problems: validation, files, sampler, symbolic distance, enumeration, rendering."""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import re
from collections import Counter
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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
from neurovm.errors import NeurovmError

# The interfaces.md example (= the paper's running example, Figure 3).
EXAMPLE = {
    "bases": 7,
    "max_height": 3,
    "start": [["b0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []],
    "goal": [["b0", "b4"], ["b1"], [], ["b2", "b3"], [], [], []],
}


def example(**changes):
    obj = copy.deepcopy(EXAMPLE)
    obj.update(changes)
    return obj


def rejected(obj, source="problem.json") -> str:
    """The message from_json gives for ``obj``; it must be one line naming the source."""
    with pytest.raises(NeurovmError) as info:
        Problem.from_json(obj, source=source)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{source}: ")
    return message


# --------------------------------------------------------------------------- the dataclass


def test_example_loads_with_all_fields():
    problem = Problem.from_json(EXAMPLE)
    assert problem.bases == 7 and problem.max_height == 3
    assert problem.start[0] == ("b0", "b2", "b4")
    assert problem.goal[3] == ("b2", "b3")
    assert problem.num_blocks == 5
    assert problem.blocks == ("b0", "b1", "b2", "b3", "b4")


def test_bases_and_max_height_default_to_the_paper():
    obj = {"start": EXAMPLE["start"], "goal": EXAMPLE["goal"]}
    problem = Problem.from_json(obj)
    assert (problem.bases, problem.max_height) == (7, 3)


def test_to_json_is_the_file_format_with_lists():
    assert Problem.from_json(EXAMPLE).to_json() == EXAMPLE
    assert json.loads(json.dumps(Problem.from_json(EXAMPLE).to_json())) == EXAMPLE


def test_constructor_validates_and_normalises_to_tuples():
    problem = Problem(start=EXAMPLE["start"], goal=EXAMPLE["goal"])
    assert problem == Problem.from_json(EXAMPLE)
    assert hash(problem) == hash(Problem.from_json(EXAMPLE))
    assert isinstance(problem.start, tuple) and isinstance(problem.start[0], tuple)
    with pytest.raises(NeurovmError, match=r"^<problem>: start has 0 towers, expected bases = 7$"):
        Problem()
    with pytest.raises(NeurovmError, match="appears twice"):
        Problem(bases=2, start=[["b0"], ["b0"]], goal=[["b0"], []])


def test_problem_is_frozen():
    problem = Problem.from_json(EXAMPLE)
    with pytest.raises(FrozenInstanceError):
        problem.bases = 3  # type: ignore[misc]


def test_blocks_sort_by_number_not_text():
    start = [[f"b{n}" for n in range(i, i + 2)] for i in range(0, 12, 2)]
    problem = Problem(bases=6, max_height=2, start=start, goal=start)
    assert problem.blocks == tuple(f"b{n}" for n in range(12))
    assert problem.blocks.index("b10") == 10


def test_one_block_problems_are_valid_files():
    # A file may hold an already-solved problem; only the sampler insists on distance > 0.
    problem = Problem.from_json({"bases": 1, "max_height": 1, "start": [["b0"]], "goal": [["b0"]]})
    assert problem.num_blocks == 1


# --------------------------------------------------------------------------- validation rules

BAD = [
    # (obj, exact message after "problem.json: ", or a regex fragment if it starts with "~")
    (example(foo=1), "unknown key 'foo'"),
    (example(foo=1, bar=2), "unknown keys 'foo', 'bar'"),
    ({}, "missing key 'start'"),
    ({"start": EXAMPLE["start"]}, "missing key 'goal'"),
    ({"goal": EXAMPLE["goal"]}, "missing key 'start'"),
    (example(bases=0), "bases must be a positive integer, got 0"),
    (example(bases=-7), "bases must be a positive integer, got -7"),
    (example(bases=True), "bases must be a positive integer, got true"),
    (example(bases=7.0), "bases must be a positive integer, got 7.0"),
    (example(bases="7"), "bases must be a positive integer, got '7'"),
    (example(bases=None), "bases must be a positive integer, got null"),
    (example(bases=[7]), "bases must be a positive integer, got [7]"),
    (example(max_height=0), "max_height must be a positive integer, got 0"),
    (example(max_height=False), "max_height must be a positive integer, got false"),
    (example(max_height=2.5), "max_height must be a positive integer, got 2.5"),
    (example(start="b0 b1"), "~start must be a list of towers .*, got 'b0 b1'"),
    (example(start={"t0": ["b0"]}), "~start must be a list of towers"),
    (example(goal=None), "~goal must be a list of towers .*, got null"),
    (
        example(start=["b0"] + EXAMPLE["start"][1:]),
        "start tower 0 must be a list of block names, got 'b0'",
    ),
    (
        example(goal=EXAMPLE["goal"][:3] + [None] + EXAMPLE["goal"][4:]),
        "goal tower 3 must be a list of block names, got null",
    ),
    (
        example(start=[[0, "b2", "b4"]] + EXAMPLE["start"][1:]),
        "start tower 0 holds 0, expected a block name like 'b0'",
    ),
    (
        example(start=[["b0", ["b2"], "b4"]] + EXAMPLE["start"][1:]),
        '~start tower 0 holds \\["b2"\\]',
    ),
    (example(goal=[["b0", {"b": 4}]] + EXAMPLE["goal"][1:]), '~goal tower 0 holds \\{"b": 4\\}'),
    (example(start=EXAMPLE["start"][:6]), "start has 6 towers, expected bases = 7"),
    (example(goal=EXAMPLE["goal"] + [[]]), "goal has 8 towers, expected bases = 7"),
    (example(goal=[[], [], [], []]), "goal has 4 towers, expected bases = 7"),
    (example(bases=6), "start has 7 towers, expected bases = 6"),
    (
        example(goal=[["b0"], [], [], ["b1", "b2", "b3", "b4"], [], [], []]),
        "goal tower 3 has 4 blocks, more than max_height 3",
    ),
    (
        example(start=[["b0", "b2", "b4", "b3"], [], [], [], ["b1"], [], []]),
        "start tower 0 has 4 blocks, more than max_height 3",
    ),
    (example(max_height=2), "start tower 0 has 3 blocks, more than max_height 2"),
    (
        {"bases": 2, "max_height": 1, "start": [["b0", "b1", "b2"], []], "goal": [[], []]},
        "start has 3 blocks, more than bases * max_height = 2",
    ),
    (
        example(start=[["b0", "b2", "b2"], [], ["b3"], [], ["b1"], [], []]),
        "block b2 appears twice in start",
    ),
    (
        example(goal=[["b0", "b4"], ["b1"], [], ["b2", "b3"], ["b2"], [], []]),
        "block b2 appears twice in goal",
    ),
    (
        example(start=[["b0", "b2", "x"], [], ["b3"], [], ["b1"], [], []]),
        "block names must be b0..b4, got 'x'",
    ),
    (
        example(start=[["b0", "b2", "b5"], [], ["b3"], [], ["b1"], [], []]),
        "block names must be b0..b4, got 'b5'",
    ),
    (
        example(start=[["b0", "b2", "b04"], [], ["b3"], [], ["b1"], [], []]),
        "block names must be b0..b4, got 'b04'",
    ),
    (
        example(start=[["B0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []]),
        "block names must be b0..b4, got 'B0'",
    ),
    (
        example(start=[[" b0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []]),
        "block names must be b0..b4, got ' b0'",
    ),
    (
        {"bases": 1, "max_height": 1, "start": [["t0"]], "goal": [["b0"]]},
        "block names must be b0, got 't0'",
    ),
    (
        example(goal=[["b0", "b4"], ["b1"], [], ["b2", "x"], [], [], []]),
        "block names must be b0..b4, got 'x'",
    ),
    (example(goal=[["b0", "b4"], ["b1"], [], ["b2"], [], [], []]), "block b3 is missing from goal"),
    (example(goal=[["b0"], ["b1"], [], ["b2"], [], [], []]), "blocks b3, b4 are missing from goal"),
    (
        example(goal=[[], [], [], [], [], [], []]),
        "~blocks b0, b1, b2, b3, b4 are missing from goal",
    ),
    (
        example(goal=[["b0", "b4"], ["b1"], [], ["b2", "b3"], ["b5"], [], []]),
        "block b5 is in goal but not in start",
    ),
    (
        example(goal=[["b0", "b4"], ["b1"], [], ["b2", "b5"], [], [], []]),
        "block b5 is in goal but not in start",
    ),
    (example(start=[[]] * 7, goal=[[]] * 7), "start has no blocks; a problem needs at least one"),
    (example(start=[[]] * 7), "start has no blocks; a problem needs at least one"),
    ([EXAMPLE], "~expected a problem object with keys 'start' and 'goal', got \\["),
    ("problem", "~expected a problem object"),
    (None, "~expected a problem object .*, got null"),
    (3, "~expected a problem object .*, got 3"),
]


@pytest.mark.parametrize(("obj", "expected"), BAD, ids=[str(i) for i in range(len(BAD))])
def test_every_rule_gives_one_line_naming_the_violation(obj, expected):
    message = rejected(obj)
    body = message.removeprefix("problem.json: ")
    if expected.startswith("~"):
        assert re.search(expected[1:], body), body
    else:
        assert body == expected


def test_messages_quote_long_values_briefly():
    message = rejected(example(bases="x" * 500))
    assert len(message) < 120


def test_python_tuples_are_accepted_like_json_lists():
    obj = example(start=tuple(tuple(t) for t in EXAMPLE["start"]))
    assert Problem.from_json(obj) == Problem.from_json(EXAMPLE)


def test_goal_base_positions_do_not_matter_to_validation():
    obj = example(goal=[[], [], [], [], ["b1"], ["b0", "b4"], ["b2", "b3"]])
    assert Problem.from_json(obj).goal[6] == ("b2", "b3")


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-3, 12)
    | st.floats(allow_nan=False)
    | st.text(max_size=4)
    | st.sampled_from(["b0", "b1", "b2", "b3", "b4", "b5"]),
    lambda inner: (
        st.lists(inner, max_size=8) | st.dictionaries(st.text(max_size=10), inner, max_size=5)
    ),
    max_leaves=30,
)


@settings(max_examples=300, deadline=None)
@given(obj=json_values)
def test_arbitrary_json_is_a_problem_or_one_clean_error(obj):
    try:
        problem = Problem.from_json(obj, source="fuzz.json")
    except NeurovmError as error:
        assert "\n" not in str(error) and str(error).startswith("fuzz.json: ")
    else:
        assert Problem.from_json(problem.to_json()) == problem


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(["bases", "max_height", "start", "goal"]), value=json_values)
def test_any_one_field_replaced_is_accepted_only_if_valid(key, value):
    obj = example(**{key: value})
    try:
        problem = Problem.from_json(obj, source="fuzz.json")
    except NeurovmError as error:
        assert "\n" not in str(error) and str(error).startswith("fuzz.json: ")
    else:
        assert problem.to_json()[key] == value


# --------------------------------------------------------------------------- round trips


@st.composite
def problems(draw):
    """Any valid problem (towers in any block order, unlike the paper's sampler)."""
    bases = draw(st.integers(1, 7))
    max_height = draw(st.integers(1, 4))
    n = draw(st.integers(1, min(8, bases * max_height)))

    def towers():
        order = draw(st.permutations([f"b{i}" for i in range(n)]))
        built: list[list[str]] = [[] for _ in range(bases)]
        for name in order:
            room = [k for k, tower in enumerate(built) if len(tower) < max_height]
            built[draw(st.sampled_from(room))].append(name)
        return built

    return Problem(bases=bases, max_height=max_height, start=towers(), goal=towers())


@settings(max_examples=200, deadline=None)
@given(problem=problems())
def test_json_round_trip(problem):
    text = json.dumps(problem.to_json())
    assert Problem.from_json(json.loads(text)) == problem


def test_save_and_load_one_problem(tmp_path):
    path = tmp_path / "problem.json"
    problem = Problem.from_json(EXAMPLE)
    save_problems(path, problem)
    assert json.loads(path.read_text()) == EXAMPLE  # a single object, not a set
    assert load_problem(path) == problem
    assert load_problems(path) == [problem]
    assert load_problem(str(path)) == problem


def test_save_and_load_a_problem_set(tmp_path):
    path = tmp_path / "problems.json"
    rng = np.random.default_rng(5)
    batch = [sample_problem(rng, n) for n in range(2, 8)]
    save_problems(path, batch)
    assert isinstance(json.loads(path.read_text()), list)
    assert load_problems(path) == batch
    save_problems(path, batch[:1])
    assert load_problem(path) == batch[0]  # a set of one is fine for load_problem
    assert sorted(os.listdir(tmp_path)) == ["problems.json"]  # no temp files left


def test_save_replaces_atomically_and_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "problems.json"
    first = Problem.from_json(EXAMPLE)
    save_problems(path, first)
    before = path.read_text()

    def refuse(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(
        NeurovmError, match=r"problems\.json: cannot write: No space left on device"
    ):
        save_problems(path, [sample_problem(np.random.default_rng(0), 3)])
    assert path.read_text() == before
    assert sorted(os.listdir(tmp_path)) == ["problems.json"]


def test_save_refuses_an_empty_set_and_a_missing_folder(tmp_path):
    with pytest.raises(NeurovmError, match="empty problem set"):
        save_problems(tmp_path / "p.json", [])
    with pytest.raises(NeurovmError, match="cannot write"):
        save_problems(tmp_path / "missing" / "p.json", Problem.from_json(EXAMPLE))
    with pytest.raises(TypeError):
        save_problems(tmp_path / "p.json", [EXAMPLE])


# --------------------------------------------------------------------------- bad files


def load_error(path) -> str:
    with pytest.raises(NeurovmError) as info:
        load_problems(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}")
    return message


def test_a_bad_entry_in_a_set_is_named_by_index(tmp_path):
    path = tmp_path / "problems.json"
    rng = np.random.default_rng(1)
    entries = [sample_problem(rng, 4).to_json() for _ in range(5)]
    entries[3]["goal"][0].append("b9")
    path.write_text(json.dumps(entries))
    message = load_error(path)
    assert message.startswith(f"{path}[3]: ")
    assert "b9" in message


def test_a_non_object_entry_in_a_set_is_named_by_index(tmp_path):
    path = tmp_path / "problems.json"
    path.write_text(json.dumps([EXAMPLE, EXAMPLE, [1, 2]]))
    assert load_error(path).startswith(f"{path}[2]: expected a problem object")


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"", "not JSON: Expecting value at line 1 column 1"),
        (b'{"bases": 7,', "not JSON"),
        (b"bases: 7", "not JSON"),
        (b"[]", "empty problem set, expected at least one problem"),
        (b"7", "expected a problem object or a list of them, got 7"),
        (b'"problem"', "expected a problem object or a list of them, got 'problem'"),
        (b"null", "expected a problem object or a list of them, got null"),
        (b"\xff\xfe{}", "not JSON: the file is not UTF-8 text"),
        ('{"bases": 7}'.encode("utf-16-le"), "not JSON: a NUL byte at line 1 (UTF-16"),  # no BOM
        (json.dumps(EXAMPLE).encode() + b"\n\0", "not JSON: a NUL byte at line 2"),  # (fuzz21 C2)
        (
            json.dumps(EXAMPLE).replace('"bases": 7', '"bases": NaN').encode(),
            "NaN is not a JSON number",
        ),
        (b'{"start": [], "start": [], "goal": []}', "duplicate key 'start'"),
        (b"[" * 100_000 + b"]" * 100_000, "nested more than 64 levels deep"),  # (prob34 X1)
    ],
)
def test_bad_files_give_one_line_naming_the_file(tmp_path, content, expected):
    path = tmp_path / "problem.json"
    path.write_bytes(content)
    assert expected in load_error(path)


def test_utf8_byte_order_mark_is_tolerated(tmp_path):
    path = tmp_path / "problem.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(EXAMPLE).encode())
    assert load_problem(path) == Problem.from_json(EXAMPLE)


def test_unreadable_files(tmp_path):
    assert "cannot read: No such file or directory" in load_error(tmp_path / "nope.json")
    assert "cannot read" in load_error(tmp_path)  # a directory


def test_load_problem_wants_exactly_one(tmp_path):
    path = tmp_path / "problems.json"
    path.write_text(json.dumps([EXAMPLE, EXAMPLE]))
    with pytest.raises(
        NeurovmError, match=r"problems\.json: holds a set of 2 problems, expected exactly one$"
    ):
        load_problem(path)
    # fuzz17 B8: a set is counted before its problems are checked (a second one that is no
    # problem at all does not change the answer); a set of one is that problem
    path.write_text(json.dumps([EXAMPLE, {"bases": "x"}]))
    with pytest.raises(NeurovmError, match=r"holds a set of 2 problems, expected exactly one$"):
        load_problem(path)
    path.write_text(json.dumps([EXAMPLE]))
    assert load_problem(path) == load_problems(path)[0]


# --------------------------------------------------------------------------- symbolic distance


def test_paper_example_distance_by_hand():
    # goal pairs: (b0,b4), (b2,b3); start pairs: (b0,b2), (b2,b4); none shared -> 2.
    assert on_top_pairs(EXAMPLE["start"]) == {("b0", "b2"), ("b2", "b4")}
    assert on_top_pairs(EXAMPLE["goal"]) == {("b0", "b4"), ("b2", "b3")}
    assert symbolic_distance(EXAMPLE["goal"], EXAMPLE["start"]) == 2
    assert symbolic_distance(EXAMPLE["goal"], EXAMPLE["goal"]) == 0


@pytest.mark.parametrize(
    ("goal", "final", "distance"),
    [
        ([["b0", "b1", "b2"]], [["b0", "b1", "b2"]], 0),
        ([["b0", "b1", "b2"]], [["b0", "b1"], ["b2"]], 1),  # the top block fell off
        ([["b0", "b1", "b2"]], [["b0"], ["b1", "b2"]], 1),
        ([["b0", "b1", "b2"]], [["b0"], ["b1"], ["b2"]], 2),
        ([["b0", "b1", "b2"]], [["b2", "b1", "b0"]], 2),  # reversed: no pair in the right order
        ([["b0", "b1", "b2"]], [["b0", "b2", "b1"]], 2),
        ([["b0", "b1"], ["b2"]], [[], ["b0", "b1"], ["b2"]], 0),  # other bases are fine
        ([["b0"], ["b1"], ["b2"]], [["b2", "b1", "b0"]], 0),  # goal on the ground: nothing to meet
        ([["b0", "b1"]], [["b0"]], 1),  # b1 held or lost
        ([[], []], [[], []], 0),
    ],
)
def test_symbolic_distance_by_hand(goal, final, distance):
    assert symbolic_distance(goal, final) == distance


def coordinate_distance(goal, final) -> int:
    """Paper eq. (10) on block coordinates (x = base, z = level), s = 1: an independent oracle."""
    xz = {name: (k, h) for k, tower in enumerate(final) for h, name in enumerate(tower)}

    def on_top(block):
        if block not in xz:
            return None
        x, z = xz[block]
        above = [(zz, b) for b, (xx, zz) in xz.items() if abs(xx - x) < 0.5 and zz > z]
        return min(above)[1] if above else None

    return sum(
        1 for tower in goal for below, top in itertools.pairwise(tower) if on_top(below) != top
    )


@settings(max_examples=200, deadline=None)
@given(problem=problems())
def test_symbolic_distance_matches_the_coordinate_definition(problem):
    assert symbolic_distance(problem.goal, problem.start) == coordinate_distance(
        problem.goal, problem.start
    )


# --------------------------------------------------------------------------- enumeration


def test_two_blocks_on_two_bases_by_hand():
    # Together on t0 or t1, in either order (4); apart, b0 left or right (2): 6 states.
    expected = {
        (("b0", "b1"), ()),
        (("b1", "b0"), ()),
        ((), ("b0", "b1")),
        ((), ("b1", "b0")),
        (("b0",), ("b1",)),
        (("b1",), ("b0",)),
    }
    states = all_states(2, 2, 3)
    assert len(states) == 6 and set(states) == expected
    # Goals with a pair (4 of them) each miss from 4 starts: 16 problems.
    assert len(all_problems(2, 2, 3)) == 16


def count_by_assignment(blocks: int, bases: int, max_height: int) -> int:
    """Independent count: assign blocks to bases, then order each tower (sizes <= max_height)."""
    total = 0
    for assignment in itertools.product(range(bases), repeat=blocks):
        sizes = Counter(assignment)
        if max(sizes.values()) <= max_height:
            total += math.prod(math.factorial(size) for size in sizes.values())
    return total


@pytest.mark.parametrize(
    ("blocks", "bases", "max_height"),
    [
        (1, 1, 1),
        (1, 3, 2),
        (2, 2, 3),
        (3, 3, 3),
        (3, 3, 1),
        (3, 2, 2),
        (4, 2, 2),
        (4, 3, 2),
        (5, 3, 2),
    ],
)
def test_all_states_count_matches_an_independent_count(blocks, bases, max_height):
    states = all_states(blocks, bases, max_height)
    assert len(states) == count_by_assignment(blocks, bases, max_height)
    assert len(set(states)) == len(states)
    for state in states:
        Problem(bases=bases, max_height=max_height, start=state, goal=state)  # each is valid


def test_all_states_without_a_height_limit_is_the_rising_factorial():
    # b_n goes in any of (bases + n) slots: 3 * 4 * 5 = 60 for 3 blocks on 3 bases.
    assert len(all_states(3, 3, 3)) == 60
    assert len(all_states(4, 2, 4)) == 2 * 3 * 4 * 5
    assert all_states(4, 2, 1) == []  # does not fit


def test_all_problems_three_blocks_on_three_bases():
    states = all_states(3, 3, 3)
    problems_ = all_problems(3, 3, 3)
    brute = [(s, g) for s in states for g in states if symbolic_distance(g, s) > 0]
    assert [(p.start, p.goal) for p in problems_] == brute
    assert all(p.bases == 3 and p.max_height == 3 for p in problems_)
    assert len(set(problems_)) == len(problems_)


def test_enumeration_rejects_bad_sizes():
    with pytest.raises(NeurovmError, match="blocks must be at least 1, got 0"):
        all_states(0, 3, 3)
    with pytest.raises(NeurovmError, match="bases must be an integer"):
        all_problems(2, True, 3)


# --------------------------------------------------------------------------- sampler


def assert_paper_sample(problem: Problem, num_blocks: int, bases: int, max_height: int) -> None:
    assert (problem.bases, problem.max_height, problem.num_blocks) == (
        bases,
        max_height,
        num_blocks,
    )
    assert symbolic_distance(problem.goal, problem.start) > 0
    for towers in (problem.start, problem.goal):
        assert len(towers) == bases
        names = [name for tower in towers for name in tower]
        assert sorted(names, key=lambda b: int(b[1:])) == [f"b{n}" for n in range(num_blocks)]
        for tower in towers:
            assert len(tower) <= max_height
            numbers = [int(name[1:]) for name in tower]
            assert numbers == sorted(numbers)  # blocks are placed b0, b1, ... in turn


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), num_blocks=st.integers(2, 7))
def test_any_sampled_problem_is_valid(seed, num_blocks):
    problem = sample_problem(np.random.default_rng(seed), num_blocks)
    assert_paper_sample(problem, num_blocks, 7, 3)
    assert Problem.from_json(problem.to_json()) == problem


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), data=st.data())
def test_sampler_works_for_every_size_it_accepts(seed, data):
    bases = data.draw(st.integers(2, 5))
    max_height = data.draw(st.integers(2, 4))
    num_blocks = data.draw(st.integers(2, bases * max_height))
    problem = sample_problem(np.random.default_rng(seed), num_blocks, bases, max_height)
    assert_paper_sample(problem, num_blocks, bases, max_height)


def test_sampler_is_deterministic_per_seed():
    def batch(seed):
        rng = np.random.default_rng(seed)
        return [sample_problem(rng, n) for n in (3, 4, 5, 6, 7) for _ in range(10)]

    assert batch(42) == batch(42)
    assert batch(42) != batch(43)


def test_sampler_distribution_two_blocks_two_bases():
    # Each raw state has probability 1/4: [b0 b1][], [][b0 b1], [b0][b1], [b1][b0].
    # Distance > 0 needs a stacked goal and an unstacked start: 4 problems, 1/4 each.
    rng = np.random.default_rng(7)
    counts = Counter((p.start, p.goal) for p in (sample_problem(rng, 2, 2, 3) for _ in range(4000)))
    stacked = [(("b0", "b1"), ()), ((), ("b0", "b1"))]
    apart = [(("b0",), ("b1",)), (("b1",), ("b0",))]
    assert set(counts) == {(s, g) for s in apart for g in stacked}
    for count in counts.values():
        assert abs(count - 1000) < 140  # about 5 standard deviations


def test_sampler_spreads_blocks_uniformly_over_bases():
    # Swapping bases maps problems to problems of equal probability, so b0's base is uniform.
    rng = np.random.default_rng(11)
    counts = Counter(
        next(k for k, tower in enumerate(p.start) if "b0" in tower)
        for p in (sample_problem(rng, 5) for _ in range(3500))
    )
    assert sorted(counts) == list(range(7))
    assert all(abs(count - 500) < 110 for count in counts.values())


def test_sampler_skips_full_towers():
    rng = np.random.default_rng(3)
    for _ in range(50):
        problem = sample_problem(rng, 4, 2, 2)  # exactly fills both towers
        assert all(len(tower) == 2 for tower in problem.start + problem.goal)
    problem = sample_problem(rng, 21)  # the paper's full 7 x 3 grid
    assert all(len(tower) == 3 for tower in problem.start)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (
            (1,),
            "num_blocks must be at least 2 (a problem with one block is always already solved), got 1",
        ),
        ((0,), "num_blocks must be at least 2"),
        ((True,), "num_blocks must be an integer, got true"),
        ((3.0,), "num_blocks must be an integer, got 3.0"),
        ((3, 1), "num_bases must be at least 2"),
        ((3, 7, 1), "max_height must be at least 2"),
        ((22,), "num_blocks 22 does not fit on 7 bases of max_height 3 (at most 21)"),
        ((5, 2, 2), "num_blocks 5 does not fit on 2 bases of max_height 2 (at most 4)"),
        # the limits before any sampling (10**4 bases sampled for 38 s, 10**30 for ever)
        ((3, 11), "num_bases must be at most 10, got 11"),
        ((3, 10**30), "num_bases must be at most 10"),
        ((3, 7, 10**4), "max_height must be at most"),
    ],
)
def test_sampler_rejects_sizes_it_cannot_sample(args, expected):
    with pytest.raises(NeurovmError) as info:
        sample_problem(np.random.default_rng(0), *args)
    assert str(info.value).startswith(expected)


def test_sampler_wants_a_generator():
    with pytest.raises(TypeError):
        sample_problem(np.random.RandomState(0), 3)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- rendering


def test_format_towers_paper_example():
    assert format_towers(EXAMPLE["start"]).splitlines() == [
        "b4",
        "b2",
        "b0      b3      b1",
        "--  --  --  --  --  --  --",
        "t0  t1  t2  t3  t4  t5  t6",
    ]


def test_format_towers_pads_to_height_and_widens_for_long_names():
    text = format_towers([["b10"], []], height=3)
    assert text.splitlines() == ["", "", "b10", "---  ---", "t0   t1"]
    assert format_towers([[], []]).splitlines() == ["--  --", "t0  t1"]


def test_format_problem_shows_start_and_goal_side_by_side():
    lines = format_problem(Problem.from_json(EXAMPLE)).splitlines()
    assert lines[0].split() == ["start", "goal"]
    assert len(lines) == 1 + 3 + 2
    assert lines[1].strip() == "b4"
    assert lines[2].split() == ["b2", "b4", "b3"]
    assert lines[-1].split() == [f"t{k}" for k in range(7)] * 2
