"""Gradients of the NVM's outputs with respect to initial weights W(0), against central
finite differences in float64, and the gate layer detached from the graph."""

from __future__ import annotations

import pytest
import torch

from neurovm.asm import assemble
from neurovm.nvm import NVM, compile_program
from neurovm.rvm import run_rvm

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# key a -> (f) -> b -> (g) -> jnt, over several ticks; `store g` (plastic variant) writes a
# recalled joint vector back under another key, so later recalls see a learned association
PROGRAM = """
.register a p q nil
.register b u v w
.real jnt 3
.connection f a b
.memory f p u
.memory f q v
.memory f nil w
.connection g b jnt {plastic}
.memory g u [0.3, -0.2, 0.7]
.memory g v [0.1, 0.5, -0.6]
.memory g w [-0.4, 0.2, 0.9]
main:
    put a p
    recall f
    recall g | put a q
    recall f
    recall g | put a nil
    {store}
    recall f
    recall g
    halt
"""
EPS = 1e-6
RTOL = 1e-6


def make(plastic: bool) -> NVM:
    text = PROGRAM.format(
        plastic="plastic" if plastic else "", store="recall f\n    store g" if plastic else "nop"
    )
    return NVM(compile_program(assemble(text, "grad.nasm"), seed=1), dtype=torch.float64)


def loss_of(nvm: NVM, name: str, w: torch.Tensor, batch: int = 1) -> torch.Tensor:
    run = nvm.run(batch=batch, weights={name: w}, outputs=("jnt",))
    outs = [v for per in run.outputs["jnt"] for _, v in per]
    assert len(outs) == 3 * batch  # one per `recall g`
    return sum((v**2).sum() for v in outs)  # type: ignore[return-value]


def check_against_finite_differences(
    nvm: NVM, name: str, w0: torch.Tensor, batch: int = 1, n_entries: int = 8
) -> None:
    w = w0.clone().requires_grad_(True)
    loss = loss_of(nvm, name, w, batch)
    (grad,) = torch.autograd.grad(loss, w)
    assert grad.abs().max() > 1e-3  # the loss really depends on this connection
    gen = torch.Generator().manual_seed(0)
    flat = grad.flatten()
    # the largest entries plus random ones (zeros included)
    picks = set(flat.abs().topk(n_entries // 2).indices.tolist())
    picks |= set(torch.randint(0, flat.numel(), (n_entries,), generator=gen).tolist())
    for i in sorted(picks):
        e = torch.zeros(flat.numel(), dtype=torch.float64)
        e[i] = EPS
        e = e.view_as(w0)
        with torch.no_grad():
            fd = (loss_of(nvm, name, w0 + e, batch) - loss_of(nvm, name, w0 - e, batch)) / (2 * EPS)
        assert flat[i].item() == pytest.approx(fd.item(), rel=RTOL, abs=1e-9), i


def test_outputs_match_the_oracle() -> None:
    """The recorded outputs are what the RVM says jnt becomes, at the same ticks."""
    for plastic in (False, True):
        nvm = make(plastic)
        ref = run_rvm(nvm.compiled.program, outputs=("jnt",))
        got = nvm.run(outputs=("jnt",)).outputs["jnt"][0]
        assert [t for t, _ in got] == [t for t, _ in ref.outputs["jnt"]]
        for (_, v), (_, r) in zip(got, ref.outputs["jnt"]):
            assert v.tolist() == pytest.approx(list(r), abs=1e-12)
    # the plastic variant really recalls a stored vector: [0.1, 0.5, -0.6] under key w
    ref = run_rvm(make(True).compiled.program, outputs=("jnt",))
    assert ref.outputs["jnt"][-1][1] == pytest.approx((0.1, 0.5, -0.6))


def test_gradient_through_the_first_connection() -> None:
    """d loss / d W_f: through sigma in b and then W_g, at three recalls."""
    nvm = make(plastic=False)
    check_against_finite_differences(nvm, "f", nvm.compiled.weights["f"])


def test_gradient_through_the_output_connection() -> None:
    nvm = make(plastic=False)
    check_against_finite_differences(nvm, "g", nvm.compiled.weights["g"])


def test_gradient_through_a_store_erase_update() -> None:
    """W_g is plastic and stored into mid-run: the gradient flows through eq. 4 as well."""
    nvm = make(plastic=True)
    check_against_finite_differences(nvm, "g", nvm.compiled.weights["g"])
    check_against_finite_differences(nvm, "f", nvm.compiled.weights["f"])


def test_gradient_with_per_instance_weights() -> None:
    """A [B, N, M] leaf: each instance's slice gets its own gradient."""
    nvm = make(plastic=True)
    c = nvm.compiled
    w0 = torch.stack(
        [
            c.weights["f"],
            c.compile_memory("f", {"p": "w", "nil": "u"}),
            c.compile_memory("f", {"q": "u"}),
        ]
    )  # [3, N_b, N_a]
    check_against_finite_differences(nvm, "f", w0, batch=3, n_entries=12)


def test_gates_are_detached() -> None:
    """No gradient path through exe: the gate layer is a step function of ipt."""
    nvm = make(plastic=True)
    nvm.exe_t = nvm.exe_t.clone().requires_grad_(True)
    w = nvm.compiled.weights["f"].clone().requires_grad_(True)
    inc = nvm.compiled.weights["inc"].clone().requires_grad_(True)  # drives ipt, hence gates
    run = nvm.run(weights={"f": w, "inc": inc}, outputs=("jnt",), record=True)
    loss = sum((v**2).sum() for _, v in run.outputs["jnt"][0])
    g_exe, g_w = torch.autograd.grad(loss, [nvm.exe_t, w], allow_unused=True)
    assert g_exe is None
    assert g_w is not None and g_w.abs().max() > 0
    assert not run.rows.gates.requires_grad
    assert run.acts["ipt"].requires_grad  # ipt is in the graph; the step cuts it off
    # and the run under autograd is the same run as without
    with torch.no_grad():
        plain = nvm.run(outputs=("jnt",))
    assert run.ticks == plain.ticks
    for (t1, v1), (t2, v2) in zip(run.outputs["jnt"][0], plain.outputs["jnt"][0]):
        assert t1 == t2 and torch.allclose(v1.detach(), v2)
