"""Held-out campaign prob34: blocks-world problems end to end (problem files, solve, render,
the episode API). One family per section, X1, X2, ..."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clihelp import assert_one_line_error, invoke
from neurovm.blocks.problem import Problem
from neurovm.errors import NeurovmError

PROBLEM = {"bases": 3, "start": [["b0", "b1"], [], []], "goal": [["b1", "b0"], [], []]}


def _nested(depth: int) -> list:
    value: list = []
    for _ in range(depth - 1):
        value = [value]
    return value


# ------------------------------------------------------------- X1: deeply nested values
# A problem file nested a little less deeply than json.loads refuses (about 980 levels here)
# loaded, and the message naming the offending value then rendered it with json.dumps, which
# ran out of recursion: a RecursionError traceback, exit 1 (a window of a few levels, whose
# place depends on how deep the caller's stack is). Problem.from_json on such a Python value
# (any depth) raised RecursionError too, not the one-line NeurovmError.

@pytest.mark.parametrize("where", ["set", "bases", "start", "tower", "name"])
def test_x1_a_problem_file_nested_just_under_json_s_limit_is_one_line(tmp_path, where):
    codes = set()
    for depth in range(940, 1000, 2):
        inner = "[" * depth + "]" * depth
        around = {"set": "{}", "bases": '{"bases": {}, "start": [], "goal": []}',
                  "start": '{"bases": 3, "start": {}, "goal": []}',
                  "tower": '{"bases": 3, "start": [{}, [], []], "goal": []}',
                  "name": '{"bases": 3, "start": [[{}], [], []], "goal": []}'}[where]
        text = around.replace("{}", inner, 1) if where != "set" else inner
        f = tmp_path / f"deep{depth}.json"
        f.write_text(text)
        code, out, err = invoke("solve", str(f), "--machine", "rvm")
        assert_one_line_error(code, err, f.name)
        assert out == ""
        codes.add(code)
    assert codes == {2}


def test_x1_a_problem_file_says_how_deep_it_may_nest(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(json.dumps({**PROBLEM, "bases": _nested(64)}))  # 65 levels with the object
    code, _, err = invoke("solve", str(f), "--machine", "rvm")
    assert_one_line_error(code, err, "p.json", "nested more than 64 levels")
    f.write_text(json.dumps({**PROBLEM, "bases": _nested(63)}))  # within it: the value named
    code, _, err = invoke("solve", str(f), "--machine", "rvm")
    assert_one_line_error(code, err, "bases must be a positive integer, got [[[")
    f.write_text("[" * 5000 + "]" * 5000)  # past json's own limit: the same words
    code, _, err = invoke("compare", str(f))
    assert_one_line_error(code, err, "p.json", "nested more than 64 levels")


@pytest.mark.parametrize("key", ["bases", "max_height", "start", "goal", "tower", "name"])
def test_x1_problem_from_json_names_a_deep_python_value_in_one_line(key):
    obj = json.loads(json.dumps(PROBLEM))
    deep = _nested(5000)
    if key == "tower":
        obj["start"] = [deep, [], []]  # a tower holding a deep list
    elif key == "name":
        obj["goal"][0][0] = deep
    else:
        obj[key] = deep
    with pytest.raises(NeurovmError) as info:
        Problem.from_json(obj)
    assert "\n" not in str(info.value) and len(str(info.value)) < 200
    with pytest.raises(NeurovmError):
        Problem(bases=3, start=deep, goal=[[], [], []])


def test_x1_world_towers_name_a_deep_or_huge_value_in_one_short_line():
    """check_towers (World.reset's, the Gym env's) wrote towers and names with repr: a
    RecursionError for a deep value, and a million towers gave an 8 MB message."""
    from neurovm.blocks.vocabulary import check_towers
    from neurovm.sim.world import World

    deep = _nested(5000)
    for towers in (deep, [deep, []], [[deep], []], [["b0"]] * 10**6, [["x" * 10**6], []]):
        with pytest.raises(NeurovmError) as info:
            check_towers(towers, 2)
        assert len(str(info.value)) < 200, str(info.value)[:300]
    with World(2) as world, pytest.raises(NeurovmError) as info:
        world.reset([deep, []])
    assert len(str(info.value)) < 200


# ------------------------------------------------------------- X2: a GIF of one frame
# A recording of one frame (MotionRecorder.capture() once, then save) and write_image of a
# one-frame stack passed PIL a list of one delay, which PIL's single-frame writer divides by
# 10: TypeError "unsupported operand type(s) for /: 'list' and 'int'" (test_bad_input's
# fuzz24 check of save(duration_ms=40) failed on it with Pillow 13).

@pytest.mark.parametrize("duration", [None, 40, 33.3])
def test_x2_a_recording_of_one_frame_is_a_gif_of_that_frame(tmp_path, duration):
    from PIL import Image

    from neurovm.sim.render import MotionRecorder
    from neurovm.sim.world import World

    with World(2) as world:
        world.reset([["b0"], []])
        recorder = MotionRecorder(world, width=32, height=24)
        recorder.capture()
        path = recorder.save(tmp_path / "one.gif", duration_ms=duration)
    with Image.open(path) as gif:
        assert getattr(gif, "n_frames", 1) == 1
        assert gif.size == recorder.frames[0].shape[1::-1]
        want = 10 * max(1, round((recorder.frame_duration_ms if duration is None
                                  else duration) / 10))
        assert gif.info["duration"] == want
        assert (np.asarray(gif.convert("RGB")).shape == recorder.frames[0].shape)


def test_x2_write_image_takes_a_stack_of_one_frame(tmp_path):
    from PIL import Image

    from neurovm.sim.render import write_image

    frame = np.zeros((1, 6, 8, 3), np.uint8)
    frame[0, 2, 3] = (255, 0, 0)
    write_image(tmp_path / "x.gif", frame, ".gif", duration=70.0, loop=0)
    with Image.open(tmp_path / "x.gif") as gif:
        assert gif.info["duration"] == 70
        assert tuple(np.asarray(gif.convert("RGB"))[2, 3]) == (255, 0, 0)


# ------------------------------------------------------------- X3: "-0.0 mm up"
# A survey's missed grasp said "b2 stayed behind (-0.0 mm up)" where the cube had sunk a few
# hundredths of a millimetre (survey --noise 0.2, problem 1): a rise that rounds to zero is
# 0.0, as trace tables print such angles (prob30 A2).

@pytest.mark.parametrize("rise,shown", [(-4e-5, "(0.0 mm up)"), (4e-5, "(0.0 mm up)"),
                                        (-3e-4, "(-0.3 mm up)"), (2e-3, "(2.0 mm up)")])
def test_x3_a_missed_grasp_s_rise_that_rounds_to_zero_is_0_0(rise, shown):
    from neurovm.experiments.failures import _held_events

    start = np.array([[0.1, 0.0, 0.01]])
    rows = np.repeat(start[None], 5, axis=0)
    rows[:, 0, 2] += rise
    events = _held_events(3, "lift", 100, np.zeros(5), 0.0, rows, start, {"b2": 0}, "b2",
                          "tc1_3", np.linspace(0.0, 0.03, 6))
    assert [e.type for e in events] == ["other"]
    assert events[0].detail == f"missed grasp: b2 stayed behind {shown}"


# ------------------------------------------------------------- X4: survey --resume
# `survey --resume`'s help said "as validate's and train's --resume", which continue to more
# --trials / --iterations; a survey given more --problems was refused, --resume or not, as "a
# survey with other settings (problems)", with no word of why. It cannot grow: its NVM runs
# the problems in batches of 25 up to the survey's count, so problem 0's commands in a
# survey of 1 differ from those in a survey of 2 (float32 batches: 0.0833328 against
# 0.0833327 of movement penalty). The help now says what --resume continues, and the refusal
# names the recorded count and why.

def _survey(out: Path, problems: int, *more: str) -> tuple[int, str, str]:
    return invoke("survey", "--problems", str(problems), "--blocks", "2", "--gallery", "0",
                  "--workers", "1", "--out", str(out), *more)


def test_x4_a_survey_of_another_size_is_refused_naming_its_own(tmp_path):
    out = tmp_path / "s"
    assert _survey(out, 1)[0] == 0
    first = (out / "problems.jsonl").read_text()
    for problems, more in ((2, ()), (2, ("--resume",)), (3, ("--resume", "--json"))):
        code, stdout, err = _survey(out, problems, *more)
        assert_one_line_error(code, err, f"holds a survey of 1 problem, not {problems}",
                              "--problems 1", "batches of 25")
        assert stdout == ""
    assert (out / "problems.jsonl").read_text() == first
    code, stdout, err = _survey(out, 1, "--resume", "--json")  # its own settings: continued
    assert code == 0, err
    assert json.loads(stdout)["totals"]["compiled"]["problems"] == 1
    assert (out / "problems.jsonl").read_text() == first
    code, stdout, _ = invoke("survey", "--help")
    text = " ".join(stdout.split())
    assert "--resume Continue the survey in --out, with the settings it was started with" in text


# ------------------------------------------------------------- X5: "1 towers"
# A problem of one tower for several bases said "start has 1 towers, expected bases = 3"
# (and X4's refusal "a survey of 1 problems"): one is singular, as `counted` words it.

@pytest.mark.parametrize("key", ["start", "goal"])
def test_x5_one_tower_is_one_tower(tmp_path, key):
    obj = json.loads(json.dumps(PROBLEM))
    obj[key] = [["b0", "b1"]] if key == "start" else [["b1", "b0"]]
    f = tmp_path / "p.json"
    f.write_text(json.dumps(obj))
    code, _, err = invoke("solve", str(f), "--machine", "rvm")
    assert_one_line_error(code, err, f"{key} has 1 tower, expected bases = 3")
    obj[key] = [[], [], [], []]
    f.write_text(json.dumps(obj))
    code, _, err = invoke("solve", str(f), "--machine", "rvm")
    assert_one_line_error(code, err, f"{key} has 4 towers, expected bases = 3")


# ------------------------------------------------------------- an oracle of the restacking
# No defect: the outcome of `--sim none` checked against a model of restack.nasm written
# from its source (tick costs read off the trace of the 1-block problem, 90 ticks: a call 4,
# a ret 2, a rin that goes on 6 and one that returns 5, a pop 2, every other line 1, a move
# 14): its final towers, its poses, its ticks, and distance 0 wherever the program needs at
# most one block per base. The probe behind it ran 936 problems on the RVM and 400 on the
# NVM (1 to 10 bases, max_height 1 to 6, start == goal, one tall tower at either end).

_CALL, _RET, _RIN_ON, _RIN_NIL, _POP, _MOVE = 4, 2, 6, 5, 2, 14


def _restack_model(bases: int, height: int, start, goal) -> tuple[int, list, list]:
    """(ticks, final towers, poses) of the restacking program, by hand."""
    towers, poses = [list(t) for t in start], []
    where = lambda b: next((k, t.index(b)) for k, t in enumerate(towers) if b in t)

    def move(x, dest):
        (k, h), (dk, dh) = where(x), dest
        poses.extend([f"to{k}_{height}", f"to{k}_{h}", f"tc{k}_{h}", f"tc{k}_{height}",
                      f"tc{dk}_{height}", f"tc{dk}_{dh}", f"to{dk}_{dh}", f"to{dk}_{height}"])
        towers[k].remove(x)
        towers[dk].append(x)
        return _MOVE

    def free_spot(k):
        if not towers[k]:
            return 2 + _RIN_NIL, k
        ticks, spot = free_spot(k + 1)
        return 2 + _RIN_ON + 1 + _CALL + ticks + _RET, spot

    def unstack_from(k, h):
        if h >= len(towers[k]):
            return 1 + _RIN_NIL
        x = towers[k][h]
        ticks = 1 + _RIN_ON + 4 + _CALL + unstack_from(k, h + 1) + _POP + 1 + _CALL
        found, spot = free_spot(0)
        return ticks + found + 1 + _CALL + move(x, (spot, 0)) + _RET

    def unstack_all(k):
        if k == bases:
            return 1 + _RIN_NIL
        ticks = 1 + _RIN_ON + 3 + _CALL + unstack_from(k, 1) + _POP + 1 + _CALL
        return ticks + unstack_all(k + 1) + _RET

    above = {}
    for k, t in enumerate(goal):
        for below, b in zip([f"t{k}", *t], t):
            above[below] = b

    def stack_on(y):
        if y is None:
            return 1 + _RIN_NIL
        x, ticks = above.get(y), 1 + _RIN_ON + 2
        if x is None:
            return ticks + _RIN_NIL
        k, h = where(y)
        return (ticks + _RIN_ON + 3 + _CALL + move(x, (k, h + 1)) + _CALL + stack_on(x)
                + _RET)

    def stack_all(k):
        if k == bases:
            return 1 + _RIN_NIL
        ticks = 1 + _RIN_ON + 2 + _CALL + stack_on(above.get(f"t{k}")) + _POP + 1 + _CALL
        return ticks + stack_all(k + 1) + _RET

    ticks = 2 + _CALL + unstack_all(0) + 1 + _CALL + stack_all(0) + 2
    return ticks, towers, [*poses, "rest"]


def _oracle_problems() -> list[Problem]:
    import random

    from neurovm.blocks.problem import all_problems

    rng = random.Random(34)
    out = [p for p in all_problems(3, 3, 3) if rng.random() < 0.1]
    for bases in range(1, 11):
        for height in (1, 3, 6):
            for n in sorted({1, bases}):
                names = [f"b{i}" for i in range(n)]
                for _ in range(2):
                    towers = [[], []]
                    for half in towers:
                        rng.shuffle(names)
                        t = [[] for _ in range(bases)]
                        for b in names:
                            t[rng.choice([k for k in range(bases) if len(t[k]) < height])].append(b)
                        half.extend(t)
                    out.append(Problem(bases=bases, max_height=height, start=towers[0],
                                       goal=towers[1]))
                out.append(Problem(bases=bases, max_height=height, start=towers[0],
                                   goal=towers[0]))  # start == goal
    return out


def test_the_symbolic_outcome_is_the_restacking_model_s():
    from neurovm.blocks.distance import symbolic_distance
    from neurovm.episode import solve

    problems = _oracle_problems()
    assert len(problems) > 400
    for p in problems:
        ep, _ = solve(p, "rvm", "none")
        ticks, final, poses = _restack_model(p.bases, p.max_height, p.start, p.goal)
        assert (ep.outcome, ep.ticks, ep.final, ep.poses) == ("halt", ticks, final, poses), p
        assert ep.motions == len(poses) and ep.program_final == final and ep.agrees
        assert ep.symbolic_distance == symbolic_distance(p.goal, final) == 0
        assert ep.missing_pairs == [] and ep.world_errors == []


@pytest.mark.parametrize("problem", [
    {"bases": 1, "max_height": 1, "start": [["b0"]], "goal": [["b0"]]},
    {"bases": 10, "max_height": 6,
     "start": [["b6"], ["b7"], ["b8"], ["b9"], [], [], [], [], [], [f"b{i}" for i in range(6)]],
     "goal": [[], [], [], [], [], [f"b{i}" for i in range(5, -1, -1)], ["b9", "b8", "b7", "b6"],
              [], [], []]}])
def test_the_nvm_at_the_edges_is_the_restacking_model_s(problem):
    from neurovm.episode import solve

    p = Problem.from_json(problem)
    ticks, final, poses = _restack_model(p.bases, p.max_height, p.start, p.goal)
    ep, _ = solve(p, "nvm", "none")
    assert (ep.ticks, ep.final, ep.poses, ep.symbolic_distance) == (ticks, final, poses, 0)
    assert ticks == (90 if p.bases == 1 else 1647)  # 90: the rows of its trace, by hand
