"""Seeded fuzzing of everything a user hands the CLI: problem files, programs, flags and
checkpoints (issue 10). Every generated input must end in exit 2 with one line on stderr and
no traceback, or in a normal exit where the input is valid, in bounded time and memory.

Whether a problem file is valid is decided by an independent oracle written here (not by
``blocks.problem``); flags and checkpoints are mutated with values known to be wrong or
known to be right. ``invoke`` lets any exception escape, so a bad input that is not caught
by a validation rule fails here with its traceback. Fast by default; ``-m slow`` runs ten
times as many inputs.
"""

from __future__ import annotations

import copy
import json
import resource
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from clihelp import assert_one_line_error, invoke, run_subprocess
from neurovm import limits

HUGE = "1" * 4400
TIME_LIMIT = 30.0  # s per input
RSS_LIMIT = 2 * 2**30  # bytes above the start of the test
SEED = 20260110


class Huge:
    """A JSON number of 4,400 digits (spliced into the text: Python cannot print it)."""


def _dumps(obj) -> str:
    text = json.dumps(obj, default=lambda o: "@@HUGE@@")
    return text.replace('"@@HUGE@@"', HUGE)


# --------------------------------------------------------------------------- the oracle


def _size_ok(v, top) -> bool:
    return type(v) is int and 1 <= v <= top


def problem_is_valid(obj) -> bool:
    """interfaces.md's rules and README's limits, written independently of blocks.problem."""
    if not isinstance(obj, dict) or set(obj) - {"bases", "max_height", "start", "goal"}:
        return False
    if "start" not in obj or "goal" not in obj:
        return False
    bases, height = obj.get("bases", 7), obj.get("max_height", 3)
    if not (_size_ok(bases, limits.MAX_BASES) and _size_ok(height, limits.MAX_HEIGHT)):
        return False
    seen = {}
    for key in ("start", "goal"):
        towers = obj[key]
        if not isinstance(towers, list) or len(towers) != bases:
            return False
        names = []
        for t in towers:
            if not isinstance(t, list) or len(t) > height or not all(isinstance(b, str) for b in t):
                return False
            names += t
        if len(set(names)) != len(names):
            return False
        seen[key] = names
    n = len(seen["start"])
    want = {f"b{i}" for i in range(n)}
    return n >= 1 and set(seen["start"]) == want == set(seen["goal"])


def solvable(obj) -> bool:
    return len([b for t in obj["start"] for b in t]) <= obj.get("bases", 7)


# --------------------------------------------------------------------------- generators

BAD_INTS = [0, -1, -7, 11, 100, 2000, 10**18, True, False, 7.0, "7", None, [7], Huge(), 1e400]


def random_problem(rng) -> dict:
    from neurovm.blocks.problem import sample_problem

    bases = int(rng.integers(2, limits.MAX_BASES + 1))
    p = sample_problem(rng, int(rng.integers(2, bases + 1)), bases,
                       int(rng.integers(2, limits.MAX_HEIGHT + 1)))
    return p.to_json()


def mutate_problem(rng, obj: dict) -> dict:
    obj = copy.deepcopy(obj)
    towers = lambda k: obj[k] if isinstance(obj.get(k), list) else []
    kind = rng.integers(10)
    if kind == 0:
        obj[["bases", "max_height"][rng.integers(2)]] = BAD_INTS[rng.integers(len(BAD_INTS))]
    elif kind == 1:  # rename a block
        full = [t for t in towers("start") if isinstance(t, list) and t]
        if full:
            t = full[rng.integers(len(full))]
            t[rng.integers(len(t))] = ["b" + HUGE, "b01", "x", "", "b-1", "B0", 0, None,
                                      "b99", "b" + "9" * 30][rng.integers(10)]
    elif kind == 2:
        obj[["foo", "k" * 100_000, "Bases", ""][rng.integers(4)]] = 1
    elif kind == 3:
        obj.pop(["start", "goal", "bases"][rng.integers(3)], None)
    elif kind == 4:  # move a block (may exceed max_height)
        src = [t for t in towers("goal") if isinstance(t, list) and t]
        dst = [t for t in towers("goal") if isinstance(t, list)]
        if src:
            b = src[rng.integers(len(src))].pop()
            dst[rng.integers(len(dst))].append(b)
    elif kind == 5:  # duplicate or drop a block
        full = [t for t in towers("goal") if isinstance(t, list) and t]
        if full:
            t = full[rng.integers(len(full))]
            t.append(t[0]) if rng.integers(2) else t.pop()
    elif kind == 6:  # a tower too many or too few
        t = towers("start")
        t.append([]) if rng.integers(2) else (t.pop() if t else None)
    elif kind == 7:
        obj["start"] = [["b0"] * 3, "b1", 5, None, {"b": 1}][rng.integers(5)]
    elif kind == 8:  # a tall tower at max_height + 1
        h = obj.get("max_height", 3)
        if isinstance(h, int) and not isinstance(h, bool) and 0 < h < 50:
            n = sum(len(t) for t in towers("start"))
            extra = [f"b{n + i}" for i in range(h + 1)]
            if towers("start") and isinstance(towers("start")[0], list):
                towers("start")[0].extend(extra)
                towers("goal")[-1 if towers("goal") else 0:] = [extra] if towers("goal") else []
    return obj


def problem_text(rng, obj) -> str:
    text = _dumps(obj)
    kind = rng.integers(12)
    if kind == 0:
        return text[: rng.integers(len(text))]
    if kind == 1:
        return text.replace("]", "NaN]", 1)
    if kind == 2:
        return "[" * 100_000 + "]" * 100_000
    if kind == 3:
        return text.replace("{", '{"bases": 7, ', 1)  # a duplicate key
    return text


def problem_cases(rng, n: int, tmp: Path):
    base = random_problem(rng)
    for i in range(n):
        obj = base if i % 7 == 0 else mutate_problem(rng, base)
        for _ in range(int(rng.integers(0, 3))):
            obj = mutate_problem(rng, obj)
        text = problem_text(rng, obj)
        try:
            parsed = json.loads(text)
            ok = problem_is_valid(parsed) and solvable(parsed) and "NaN" not in text \
                and HUGE not in text and text.count('"bases"') <= 1
        except (ValueError, RecursionError):
            ok = False
        f = tmp / f"p{i}.json"
        f.write_text(text)
        cmd = ["solve", str(f), "--machine", "rvm", "--json"] if i % 3 else \
            ["compare", str(f), "--json"]
        yield cmd, {0} if ok else {2}


def flag_cases(rng, n: int, tmp: Path, problem: Path, program: Path, ckpt: Path):
    blocked = str(problem / "x")
    nocuda = [] if torch.cuda.is_available() else ["cuda", "cuda:0"]
    pools = {
        "--seed": (["0", "3", str(limits.MAX_SEED)],
                   ["-1", "-" + HUGE, HUGE, "x", "1.5", "", str(limits.MAX_SEED + 1)]),
        "--device": (["cpu"], ["foo", "", "meta", "cuda:99", "xla", *nocuda]),
        "--lr": (["0.001", "1"], ["nan", "inf", "-inf", "0", "-1", "1e400", "2", "x"]),
        "--epsilon": (["0.01"], ["nan", "inf", "0", "-0.5", "3", "NaN"]),
        "--out": ([str(tmp / "o")], ["", blocked, str(problem)]),
        "--trials": (["1", str(10**12)], ["0", "-5", HUGE, "x", str(10**13)]),
        "--workers": (["1"], ["0", "-1", "100000", HUGE]),
        "--blocks": (["3"], ["2-1000000000", "99", "1", "a", "", "3-2", "-" + HUGE]),
        "--ticks": (["5"], ["0", "-1", HUGE]),
        "--start": (["0", "10"], ["-1", HUGE]),
        "--max-ticks": (["100"], ["0", str(10**7), HUGE]),
        "--problems": (["1"], ["0", "100000", HUGE]),
        "--episodes": (["2"], ["1", "0", "100000"]),
        "--iterations": (["1"], ["-1", str(10**7)]),
        "--bases": (["3"], ["1", "11", "2000", HUGE]),
        "--noisy": (["0"], ["-1", "100000"]),
        "--program": (["main"], ["nope", "", "\n", "é", "k" * 10_000]),
        "--input": (["", "  "], ["c0", "c0 c1", "\x00", "é", "a|b", "k" * 10_000]),
    }
    commands = {  # command, fixed arguments, flags it takes, whether a valid run is cheap
        "solve": ([str(problem), "--machine", "rvm"], ["--seed", "--device"], True),
        "compare": ([str(problem)], ["--seed", "--device"], True),
        "trace": ([str(problem), "--machine", "rvm"], ["--seed", "--device", "--ticks",
                                                       "--start"], True),
        "run": ([str(program), "--machine", ("rvm", "nvm")[int(rng.integers(2))]],
                ["--seed", "--device", "--max-ticks", "--program", "--input"], True),
        "asm": ([str(program)], ["--seed"], True),
        "validate": (["--blocks", "3"], ["--seed", "--out", "--trials", "--workers",
                                          "--blocks"], False),
        "train": ([], ["--seed", "--out", "--lr", "--epsilon", "--workers", "--problems",
                       "--episodes", "--iterations", "--bases", "--blocks"], False),
        "evaluate": ([str(ckpt), "--workers", "1"], ["--seed", "--problems", "--noisy",
                                                      "--workers"], False),
        "explain": ([str(ckpt)], ["--seed"], True),
    }
    names = list(commands)
    for _ in range(n):
        cmd = names[rng.integers(len(names))]
        fixed, flags, cheap = commands[cmd]
        chosen = [f for f in flags if rng.integers(3) == 0] or [flags[rng.integers(len(flags))]]
        if cmd in ("validate", "train") and "--out" not in chosen:
            chosen.append("--out")
        bad_one = None if cheap and rng.integers(3) == 0 else chosen[rng.integers(len(chosen))]
        args = [cmd, *fixed]
        for f in chosen:
            good, bad = pools[f]
            args += [f, bad[rng.integers(len(bad))] if f == bad_one else good[rng.integers(len(good))]]
        if bad_one is None:
            yield args, {0}
        else:
            yield args, {2}


PROGRAM = """\
.register cnt c0 c1 c2
.register r
.connection step cnt cnt
.mov cnt r
.memory step c0 c1
.memory step c1 c2
main:
    put cnt c0
    recall step
    mov r cnt
    halt
"""


def program_cases(rng, n: int, tmp: Path):
    tokens = PROGRAM.split()
    pool = [HUGE, "-" + HUGE, "c9", ".register", "main:", "halt", "put", "|", "[1 2",
            "[" + HUGE + "]", "1e400", "nan", "\x00", "é", "; x", "k" * 10_000,
            # the instructions and directives of issue 12
            "in", "jmp", "cmp", "jeq", "jne", "alloc", "nxt", "mem", "ref", "drf", ".heap",
            ".program", "random", "x0", "cnt=c9"]
    for i in range(n):
        lines = PROGRAM.splitlines()
        for _ in range(int(rng.integers(1, 4))):
            j = int(rng.integers(len(lines)))
            words = lines[j].split() or [""]
            words[int(rng.integers(len(words)))] = pool[rng.integers(len(pool))] \
                if rng.integers(4) else tokens[rng.integers(len(tokens))]
            lines[j] = (" " * 4 if lines[j].startswith(" ") else "") + " ".join(words)
        f = tmp / f"g{i}.nasm"
        f.write_text("\n".join(lines) + "\n")
        yield ["run" if i % 2 else "asm", str(f)], {0, 1, 2}


def checkpoint_cases(rng, n: int, tmp: Path, ckpt_path: Path):
    src = torch.load(ckpt_path, weights_only=True)
    data = ckpt_path.read_bytes()
    wrong = {
        "format": ["neurovm-train-9", "", None, 1],
        "iteration": [-1, "x", 1.5, None, True, 10**7],
        "machine": ["0" * 32, None, 5],
        "config.bases": [2, 4, 11, "3", 3.0, None, -3],
        "config.dtype": ["float16", None],
        "config.lr": [float("nan"), float("inf"), -1.0, "x"],
        "config.trainable": [[], ["inc"], "next", [1]],
        "config.blocks": [[], [99], "3", [True]],
        "weights.ik": [torch.zeros(2, 2), "w", torch.full((6, 32), float("nan")), None],
        "initial.next": [torch.ones(8, 8), torch.zeros(8, 8, dtype=torch.int64)],
        "adam.state": [{0: {}}, None, {"x": 1}],
        "adam.param_groups": [[], [{"params": [0]}], None],
        "rng.torch": [torch.zeros(3, dtype=torch.uint8), None],
        "rng.numpy_noise": [{}, None, 5],
    }
    keys = list(wrong)
    for i in range(n):
        f = tmp / f"c{i}.pt"
        kind = rng.integers(8)
        if kind == 0:
            f.write_bytes(data[: int(rng.integers(len(data)))])
        elif kind == 1:
            torch.save({"format": "neurovm-train-2", "k" * int(rng.integers(1, 10**5)): 1}, f)
        else:
            c = copy.deepcopy(src)
            for _ in range(int(rng.integers(1, 3))):
                where = keys[rng.integers(len(keys))].split(".")
                holder = c
                for k in where[:-1]:
                    holder = holder[k]
                choices = wrong[".".join(where)]
                if rng.integers(6) == 0:
                    holder.pop(where[-1], None)
                else:
                    holder[where[-1]] = choices[rng.integers(len(choices))]
            torch.save(c, f)
        yield [("evaluate", "explain")[i % 2], str(f), "--problems", "1", "--workers", "1"][
            : 2 if i % 2 else 6], {2}


# --------------------------------------------------------------------------- the harness


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    problem = d / "ok.json"
    problem.write_text(json.dumps({"bases": 5, "start": [["b0", "b1"], [], ["b2"], [], []],
                                   "goal": [["b2", "b0"], ["b1"], [], [], []]}))
    program = d / "ok.nasm"
    program.write_text(PROGRAM)
    out = d / "trained"
    code, _, err = invoke("train", "--iterations", "1", "--problems", "1", "--episodes", "3",
                          "--blocks", "3", "--bases", "3", "--workers", "1", "--heldout-problems", "0",
                          "--out", str(out))
    assert code == 0, err
    return d, problem, program, out / "checkpoint.pt"


def check(args: list[str], allowed: set[int]) -> None:
    t0 = time.perf_counter()
    code, _, err = invoke(*args)
    took = time.perf_counter() - t0
    assert took < TIME_LIMIT, (args[:4], took)
    assert code in allowed, (args[:6], code, err[-1500:])
    if code == 2:
        assert_one_line_error(code, err)
    else:
        assert "Traceback" not in err


def all_cases(files, scale: int):
    d, problem, program, ckpt = files
    rng = np.random.default_rng(SEED + scale)
    tmp = d / f"cases{scale}"
    tmp.mkdir(exist_ok=True)
    yield from problem_cases(rng, 30 * scale, tmp)
    yield from flag_cases(rng, 40 * scale, tmp, problem, program, ckpt)
    yield from program_cases(rng, 20 * scale, tmp)
    yield from checkpoint_cases(rng, 12 * scale, tmp, ckpt)


def _fuzz(files, scale):
    start = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    seen = {0: 0, 1: 0, 2: 0}
    for args, allowed in all_cases(files, scale):
        check(args, allowed)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        assert rss - start < RSS_LIMIT, (args[:4], rss)
        seen[min(allowed)] += 1
    assert seen[0] > 5 and seen[2] > 50  # both valid and invalid inputs were generated


def test_fuzz(files):
    _fuzz(files, 1)


@pytest.mark.slow
def test_fuzz_large(files):
    _fuzz(files, 10)


def test_fuzz_some_in_real_processes(files):
    """A few generated inputs through a real process: true exit codes, no hang."""
    rng = np.random.default_rng(SEED)
    d, _, _, ckpt = files
    tmp = d / "proc"
    tmp.mkdir(exist_ok=True)
    cases = list(problem_cases(rng, 4, tmp)) + list(checkpoint_cases(rng, 2, tmp, ckpt))
    for args, allowed in cases:
        p = run_subprocess(*args, timeout=120)
        assert p.returncode in allowed, (args, p.stderr[-1500:])
        if p.returncode == 2:
            assert_one_line_error(p.returncode, p.stderr)
