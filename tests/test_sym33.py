"""sym33: `neurovm explain` on the symbolic connections (`above`, `right_of`, `next`), read
against checkpoints whose change is known (weights edited by hand) and recomputed here."""

from __future__ import annotations

import pytest


def _compiled():
    from neurovm.episode import compiled_restack

    return compiled_restack(3, 3, "pybullet")


def _codecs(c, name: str):
    conn = c.program.connection(name)
    return c.codecs[conn.src], c.codecs[conn.dst]


def test_explain_associations_refuses_bad_arguments_by_name() -> None:
    """X1: a NumPy weight set raised AttributeError ('numpy.ndarray' object has no attribute
    'double'), mismatched shapes a RuntimeError from torch, a string codec AttributeError, a
    NaN weight gave in_key_span nan, and top=-2 silently dropped the last two keys."""
    from neurovm.experiments.explain_symbolic import explain_associations

    c = _compiled()
    src, dst = _codecs(c, "above")
    w0 = c.weights["above"]
    with pytest.raises(TypeError, match="w0 must be a floating-point torch.Tensor"):
        explain_associations(w0.numpy(), w0, src, dst)
    with pytest.raises(ValueError, match=r"w1 must have shape \[dst.size, src.size\] = \[16, 16\]"):
        explain_associations(w0, w0[:, :8], src, dst)
    with pytest.raises(TypeError, match="src must be a Codec"):
        explain_associations(w0, w0, "loc", dst)
    bad = w0.clone()
    bad[0, 0] = float("nan")
    with pytest.raises(ValueError, match="w1 holds NaN or infinite values"):
        explain_associations(w0, bad, src, dst)
    with pytest.raises(ValueError, match="top must be at least 1, got -2"):
        explain_associations(w0, w0, src, dst, top=-2)
    with pytest.raises(ValueError, match="per_key must be at least 1, got 0"):
        explain_associations(w0, w0, src, dst, per_key=0)
    with pytest.raises(TypeError, match="top must be an integer"):
        explain_associations(w0, w0, src, dst, top=2.5)
    rep = explain_associations(w0, w0, src, dst, top=3)
    assert len(rep["largest_association_changes"]) == 3
