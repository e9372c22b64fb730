"""`neurovm explain`: training changes read back as symbols and joint angles."""

from __future__ import annotations

import math

import pytest
import torch

from neurovm.episode import compiled_restack
from neurovm.experiments.explain import explain_checkpoint
from neurovm.nvm.learning import fast_store_erase

pytestmark = pytest.mark.sim


def test_explain_names_the_changed_associations(tmp_path):
    c = compiled_restack(3, 3, "pybullet")
    w_above = c.weights["above"]
    # "training" rewired above[l0_0] to l0_2 and turned joint m2 of pose to1_0 by 2 degrees
    tuned_above = fast_store_erase(w_above, c.encode_value("loc", "l0_0"), c.encode_value("loc", "l0_2"))
    old = c.decode_memory("ik", c.weights["ik"])["to1_0"]
    new = list(old)
    new[1] += math.radians(2.0)
    tuned_ik = fast_store_erase(c.weights["ik"], c.encode_value("tar", "to1_0"),
                                torch.tensor(new, dtype=torch.float64))
    # a complete checkpoint (explain checks it against the machine) holding those weights
    from neurovm.experiments.checkpoint import new_state, save_checkpoint
    from neurovm.experiments.train import TrainConfig, network

    cfg = TrainConfig(iterations=3, problems=1, episodes=3, blocks=(3,), bases=3,
                      trainable=("above", "ik"))
    state = new_state(cfg, network(3, "float32"))
    for _ in range(3):  # three iterations' Adam steps (zero gradients: nothing moves)
        for p in state.params.values():
            p.grad = torch.zeros_like(p)
        state.optimizer.step()
    state.iteration = 3
    with torch.no_grad():
        state.params["above"].copy_(tuned_above.float())
        state.params["ik"].copy_(tuned_ik.float())
    path = tmp_path / "ck.pt"
    save_checkpoint(path, state)
    rep = explain_checkpoint(path, top=1)
    above = rep["connections"]["above"]
    assert above["keys_decoding_differently"] == ["l0_0"]
    assert above["min_margin_tuned"] == pytest.approx(1.0)  # a clean rewiring, not noise
    ik = rep["connections"]["ik"]
    assert ik["max_joint_change_deg"] == pytest.approx(2.0, abs=1e-3)
    (top,) = ik["largest_gripper_shifts"]
    assert top["pose"] == "to1_0"
    assert 0.5 < math.hypot(*top["gripper_shift_mm_xyz"]) < 10.0  # a 2 degree turn of m2
