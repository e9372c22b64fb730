"""The restacking program (issue 3): correct on every problem, NVM trace == RVM trace.

Oracles: the symbolic world (independent of the program's bookkeeping) must end at
symbolic distance 0 with no world errors and agree with the program's own obj_at; the NVM's
decoded trace must equal the RVM's at every tick.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from neurovm.blocks.machine import problem_memories, restack_program
from neurovm.blocks.problem import Problem, all_problems, sample_problem
from neurovm.episode import restack_nvm, solve
from neurovm.rvm import RVM

RANDOM_PER_COUNT = 1000
BATCH = 100


def rvm_trace(p: Problem):
    prog = restack_program(p.bases, p.max_height)
    return RVM(prog, problem_memories(p)).run(trace=True).trace


def check_rvm_solves(p: Problem) -> int:
    ep, res = solve(p, "rvm", "none")
    assert res.outcome == "halt", (p, res.message)
    assert ep.world_errors == [], (p, ep.world_errors)
    assert ep.symbolic_distance == 0, (p, ep.final)
    assert ep.agrees, (p, ep.final, ep.program_final)
    return ep.ticks


def check_nvm_batch(problems: list[Problem], dtype: str = "float32") -> None:
    from neurovm.blocks.encode import problem_weights

    nvm = restack_nvm(problems[0].bases, problems[0].max_height, "none", dtype)
    weights = problem_weights(nvm.compiled, [problem_memories(p) for p in problems])
    with torch.no_grad():
        run = nvm.run(len(problems), weights=weights, record=True)
    for b, p in enumerate(problems):
        div = run.first_divergence(b, rvm_trace(p))
        assert div is None, (p, div)


def random_problems(n_blocks: int, count: int, seed: int) -> list[Problem]:
    rng = np.random.default_rng(seed)
    return [sample_problem(rng, n_blocks, 7) for _ in range(count)]


@pytest.mark.slow
@pytest.mark.parametrize("n_blocks", [3, 4, 5, 6, 7])
def test_random_problems_rvm_solves_and_nvm_matches(n_blocks):
    problems = random_problems(n_blocks, RANDOM_PER_COUNT, seed=100 + n_blocks)
    ticks = [check_rvm_solves(p) for p in problems]
    assert 200 < min(ticks) <= max(ticks) < 2000
    for i in range(0, len(problems), BATCH):
        check_nvm_batch(problems[i : i + BATCH])


@pytest.mark.slow
def test_exhaustive_three_blocks_on_three_bases():
    problems = all_problems(3, 3, 3)
    assert len(problems) > 1000
    for p in problems:
        check_rvm_solves(p)
    for i in range(0, len(problems), 250):
        check_nvm_batch(problems[i : i + 250])


def test_paper_failure_case_solved_symbolically():
    p = Problem.from_json(
        {
            "bases": 5,
            "start": [["b0", "b2", "b4"], ["b3"], [], ["b1"], []],
            "goal": [["b0", "b4"], ["b1"], ["b2", "b3"], [], []],
        }
    )
    assert check_rvm_solves(p) > 0
    check_nvm_batch([p], "float64")


def test_program_updates_its_own_bookkeeping():
    # after solving, the program's loc_of agrees with its obj_at and with the world
    p = random_problems(5, 1, seed=7)[0]
    ep, res = solve(p, "nvm", "none")
    loc_of = res.memories["loc_of"]
    for k, tower in enumerate(ep.final):
        for h, b in enumerate(tower):
            assert loc_of[b] == f"l{k}_{h}"


def test_too_many_blocks_is_a_user_error():
    from neurovm.errors import NeurovmError

    p = Problem.from_json(
        {"bases": 2, "start": [["b0", "b1"], ["b2"]], "goal": [["b2", "b1"], ["b0"]]}
    )
    with pytest.raises(NeurovmError, match="at most one block per base"):
        solve(p, "rvm", "none")
