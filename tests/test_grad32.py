"""Campaign grad32: the differentiable NVM's gradients and what the machine side of training
takes as weights (X1, X2, ...)."""

from __future__ import annotations

import numpy as np
import pytest

from neurovm.blocks.problem import sample_problem
from neurovm.episode import machine_commands, restack_nvm

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _problems(n: int = 2) -> list:
    return [sample_problem(np.random.default_rng(s), 3, 4) for s in range(n)]


# --------------------------------------------------------------------------- X1


@pytest.mark.parametrize("names", [("obj_at",), ("loc_of", "goal"), None])
def test_x1_weights_naming_a_problem_connection_are_refused(names):
    """A problem connection given in ``weights`` replaced every problem's memories (a whole
    weight set, dict(nvm.weights), ran the blank compiled ones: 1 motion, "halt")."""
    nvm = restack_nvm(4, 3, "none")
    weights = dict(nvm.weights) if names is None else {n: nvm.weights[n] for n in names}
    with pytest.raises(ValueError, match="a problem connection"):
        machine_commands(_problems(), "nvm", sim="none", weights=weights)


def test_x1_trainable_weights_still_run_as_before():
    nvm = restack_nvm(4, 3, "none")
    plain = machine_commands(_problems(), "nvm", sim="none")
    given = machine_commands(_problems(), "nvm", sim="none",
                             weights={"ik": nvm.weights["ik"].clone()})
    assert given.ticks == plain.ticks and given.outcomes == plain.outcomes
    assert [len(c) for c in given.commands] == [len(c) for c in plain.commands]
    assert all(len(c) > 1 for c in plain.commands)


# --------------------------------------------------------------------------- X2


def test_x2_grad_with_the_rvm_is_refused():
    """grad=True with the RVM was taken and gave Commands.means None for every problem."""
    with pytest.raises(ValueError, match="grad=True is for the NVM"):
        machine_commands(_problems(1), "rvm", sim="none", grad=True)
    run = machine_commands(_problems(1), "rvm", sim="none")  # grad=False: as before
    assert run.commands[0].means is None and run.outcomes == ["halt"]
