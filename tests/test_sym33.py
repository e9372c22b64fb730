"""sym33: `neurovm explain` on the symbolic connections (`above`, `right_of`, `next`), read
against checkpoints whose change is known (weights edited by hand) and recomputed here."""

from __future__ import annotations

import numpy as np
import pytest

from clihelp import invoke, tuned_checkpoint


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


_checkpoint = tuned_checkpoint  # (tests/clihelp.py)


def _key_lines(out: str, name: str) -> list[str]:
    """The per-key lines explain prints under connection ``name``."""
    block = out.split(f"{name}:", 1)[1].splitlines()[2:]
    return [ln.strip() for ln in block if " -> " in ln and "(tuned:" in ln]


def test_explain_sees_a_recall_moved_off_every_symbol(tmp_path) -> None:
    """X2: `above[l2_2]` pushed along a direction orthogonal to every loc pattern (3 of the 16
    dimensions hold no symbol) recalls nothing, yet explain read it "l1_3 unchanged, l0_2
    unchanged" (no s . dW x sees it) and ranked it below a key moved by 0.01, so --top 2 cut
    it. The part of dW x off the symbols is named now, recomputed here, and ranks the key."""
    import torch

    from neurovm.experiments.explain import explain_checkpoint

    c = _compiled()
    src, dst = _codecs(c, "above")
    w0 = c.weights["above"].double()
    d = np.linalg.svd(dst.patterns)[2][-1]  # orthogonal to all 13 patterns
    assert np.abs(dst.patterns @ d).max() < 1e-9
    d = d / np.abs(d).max()
    key = torch.from_numpy(src.encode("l2_2"))
    w1 = w0 + 3.0 * torch.outer(torch.from_numpy(d), key) / src.size
    x, y = torch.from_numpy(src.encode("l0_0")), torch.from_numpy(dst.encode("l0_2"))
    w1 = w1 + 0.01 * torch.outer(y - w0 @ x, x) / src.size  # a small, visible rival
    path = _checkpoint(tmp_path, {"above": w1}, ("above",))
    rep = explain_checkpoint(path, top=2)["connections"]["above"]
    assert rep["keys_decoding_differently"] == ["l2_2"]
    first, second = rep["associations"]["largest_association_changes"]
    assert first["key"] == "l2_2" and first["tuned"] is None
    dy = (w1.float().double() - w0.float().double()).numpy() @ src.encode("l2_2")
    want = np.linalg.norm(dy - dst.patterns.T @ (dst.patterns @ dy) / dst.size) / 4.0
    assert want == pytest.approx(3.0 * np.linalg.norm(d) / 4.0, rel=1e-6)
    assert first["change_outside_symbols"] == pytest.approx(want, rel=1e-6)
    assert second["key"] == "l0_0" and second["change_outside_symbols"] < 1e-6
    code, out, err = invoke("explain", str(path), "--top", "2")
    assert code == 0, err
    lines = _key_lines(out, "above")
    assert lines[0].startswith("l2_2 -> l2_3 (tuned: nothing,"), lines
    assert lines[0].endswith(f"; outside every symbol {want:.4f}"), lines
    assert "outside every symbol" not in lines[1]


def test_explain_text_shows_a_tiny_change_in_its_digits(tmp_path) -> None:
    """X3: `above[l0_0]` moved 2e-5 of the way to l0_2 read "max |dW| 0.0000, relative
    0.00%" and "away from l0_1 +0.0000, towards l0_2 +0.0000" (a direction with a change of
    zero, and a + on "away from"). Such a change is printed in two significant digits now,
    with its sign, equal to the --json figures."""
    import json

    import torch

    c = _compiled()
    src, dst = _codecs(c, "above")
    w0 = c.weights["above"].double()
    x, y = torch.from_numpy(src.encode("l0_0")), torch.from_numpy(dst.encode("l0_2"))
    w1 = w0 + 2e-5 * torch.outer(y - w0 @ x, x) / src.size
    nxt = c.weights["next"].double() + 0.01  # every weight: its stored mean is float32's 1e-9
    path = _checkpoint(tmp_path, {"above": w1, "next": nxt}, ("next", "above"))
    code, out, err = invoke("explain", str(path), "--top", "1", "--json")
    assert code == 0, err
    rep = json.loads(out)["connections"]["above"]
    (k,) = rep["associations"]["largest_association_changes"]
    moves = {m["symbol"]: m["association_change"] for m in k["associations"]}
    dw = (w1.float().double() - w0.float().double()).numpy()
    a = dst.patterns @ dw @ src.encode("l0_0") / dst.size
    assert moves["l0_1"] == pytest.approx(a[dst.index["l0_1"]], rel=1e-9) and moves["l0_1"] < 0
    assert moves["l0_2"] == pytest.approx(2e-5, rel=0.05)
    code, out, err = invoke("explain", str(path), "--top", "1")
    assert code == 0, err
    stored = json.loads(invoke("explain", str(path), "--json")[1])["connections"]["next"][
        "associations"]["mean_stored_association_change"]
    assert 0 < abs(stored) < 1e-6
    head, out = out.split("      above:")
    assert "stored associations changed by +0.0000 on average" in head  # rounding, not 1e-9
    assert "+0.0000" not in out and "0.00%" not in out and "0.0000," not in out, out
    assert f"max |dW| {rep['max_abs_change']:.1e}, relative " \
        f"{100 * rep['relative_change']:.1e}%;" in out
    (line,) = _key_lines("above:" + out, "above")
    assert line.endswith(f": away from l0_1 {moves['l0_1']:+.1e}, towards l0_2 "
                         f"{moves['l0_2']:+.1e}"), line


def test_explain_text_says_when_it_names_only_some_keys(tmp_path) -> None:
    """X4: `above` negated (every key recalls nothing) read "13 keys, 13 decode differently
    (l0_0, l0_1, l0_2, l0_3, l1_0)": five named, as if they were all. The rest are counted."""
    import torch

    c = _compiled()
    path = _checkpoint(tmp_path, {"above": -c.weights["above"]}, ("above",))
    code, out, err = invoke("explain", str(path))
    assert code == 0, err
    line = out.splitlines()[1]
    assert "; 13 keys, 13 decode differently (l0_0, l0_1, l0_2, l0_3, l1_0 and 8 more); " \
        "min margin 1.000 -> 0.000" in line, line
    few = -c.weights["above"].clone()
    src, _ = _codecs(c, "above")
    for key in ("l0_0", "l0_1", "l0_2", "l0_3", "l1_0", "l1_1", "l1_2", "l1_3"):
        x = torch.from_numpy(src.encode(key))  # these eight back as compiled: five named
        few = few + 2 * torch.outer(-few @ x, x) / src.size
    code, out, err = invoke("explain", str(_checkpoint(tmp_path, {"above": few}, ("above",))))
    assert "; 13 keys, 5 decode differently (l2_0, l2_1, l2_2, l2_3, nil); min" in out, out


def test_explain_names_a_key_that_training_bound(tmp_path) -> None:
    """X5: `to[nil]` recalls nothing in W(0) (12 of loc's 13 keys are bound); bound by hand
    to to0_0 (W moved 29 %, all of it in the keys' span), explain said "12 keys, 0 decode
    differently" and listed only unchanged keys: the one association that moved was
    skipped as unbound. It is listed now, compiled nothing, tuned to0_0, da = +1."""
    import torch

    from neurovm.experiments.explain import explain_checkpoint

    c = _compiled()
    src, dst = _codecs(c, "to")
    w0 = c.weights["to"].double()
    x, y = torch.from_numpy(src.encode("nil")), torch.from_numpy(dst.encode("to0_0"))
    assert float((w0 @ x).abs().max()) == 0.0  # unbound
    w1 = w0 + torch.outer(y - w0 @ x, x) / src.size
    path = _checkpoint(tmp_path, {"to": w1}, ("to",))
    rep = explain_checkpoint(path, top=2)["connections"]["to"]
    assert rep["keys"] == 12 and rep["keys_decoding_differently"] == ["nil"]
    a = rep["associations"]
    assert a["bound_keys"] == 12 and a["keys_recalling_differently"] == ["nil"]
    assert a["mean_stored_association_change"] == pytest.approx(0.0, abs=1e-6)
    first = a["largest_association_changes"][0]
    assert (first["key"], first["compiled"], first["tuned"]) == ("nil", None, "to0_0")
    dw = (w1.float().double() - w0.float().double()).numpy()
    want = dst.encode("to0_0") @ dw @ src.encode("nil") / dst.size
    assert first["associations"][0] == {"symbol": "to0_0", "association_change":
                                        pytest.approx(want, abs=1e-9), "direction": "towards"}
    code, out, err = invoke("explain", str(path), "--top", "2")
    assert code == 0, err
    assert "; 12 keys, 1 decode differently (nil); " in out
    assert _key_lines(out, "to")[0].startswith("nil -> nothing (tuned: to0_0, margin 0.000 -> "
                                               "1.000): towards to0_0 +1.0000"), out


def test_explain_text_shows_a_huge_change_in_powers_of_ten(tmp_path) -> None:
    """X6: one weight of `above` set to 1e30 (finite, so a valid checkpoint) printed every
    association as "+62500000940466638742293053440.0000" and "max |dW|" in 31 digits; such
    figures are in three significant digits now, equal to --json's."""
    import json

    c = _compiled()
    w1 = c.weights["above"].clone()
    w1[0, 0] = 1e30
    path = _checkpoint(tmp_path, {"above": w1}, ("above",))
    code, out, err = invoke("explain", str(path), "--top", "1")
    assert code == 0, err
    assert max(len(w) for w in out.split("\n", 1)[1].split()) < 30, out
    rep = json.loads(invoke("explain", str(path), "--top", "1", "--json")[1])
    above = rep["connections"]["above"]
    assert f"max |dW| {above['max_abs_change']:.2e}, relative " in out
    (k,) = above["associations"]["largest_association_changes"]
    m = k["associations"][0]
    assert abs(m["association_change"]) == pytest.approx(1e30 / 16, rel=1e-6)
    assert f"{m['direction']} {m['symbol']} {m['association_change']:+.2e}" in out, out


def test_the_key_span_share_of_random_codecs_is_a_share() -> None:
    """X7: explain_associations took patterns / sqrt(N) as an orthonormal basis of the keys'
    span, true only of Hadamard codecs: with random (nearly orthogonal) patterns a change
    made wholly of the keys' directions was "107 %" in their span. The share is now that of
    the orthogonal projection, recomputed here by least squares."""
    import torch

    from neurovm.experiments.explain_symbolic import explain_associations
    from neurovm.nvm.codec import Codec

    syms = tuple(f"s{i}" for i in range(6))
    src = Codec(syms, 16, rng=np.random.default_rng(0), kind="random")
    dst = Codec(syms, 16, rng=np.random.default_rng(1), kind="random")
    w0 = torch.from_numpy(sum(np.outer(dst.patterns[i + 1], src.patterns[i]) for i in range(5))
                          / 16)
    rng = np.random.default_rng(5)
    inside = rng.normal(size=(16, 6)) @ src.patterns * 0.02
    rep = explain_associations(w0, w0 + torch.from_numpy(inside), src, dst)
    assert rep["in_key_span"] == pytest.approx(1.0, abs=1e-9)
    other = rng.normal(size=(16, 16)) * 0.02
    p = src.patterns.T  # [N, S]
    proj = other @ p @ np.linalg.lstsq(p, np.eye(16), rcond=None)[0]  # rows onto the span
    want = np.linalg.norm(inside + proj) / np.linalg.norm(inside + other)
    rep = explain_associations(w0, w0 + torch.from_numpy(inside + other), src, dst)
    assert rep["in_key_span"] == pytest.approx(want, rel=1e-9)


def test_keys_tied_but_for_rounding_keep_the_codecs_order(tmp_path) -> None:
    """X8: every weight of `next` + 0.01 moves b1, b2 and t1 (their patterns do not sum to 0)
    and the other four keys by nothing but float32's rounding (1e-8); those four were
    ranked t0, nil, b0, t2, by the size of that noise. Ties within UNCHANGED keep the
    codec's order: b0, t0, t2, nil, as do the three equal moves."""
    from neurovm.experiments.explain import explain_checkpoint

    c = _compiled()
    src, dst = _codecs(c, "next")
    sums = {s: abs(float(src.encode(s).sum())) for s in src.symbols}
    moved = [s for s in src.symbols if sums[s] > 0]
    assert moved == ["b1", "b2", "t1"]
    path = _checkpoint(tmp_path, {"next": c.weights["next"] + 0.01}, ("next",))
    keys = explain_checkpoint(path, top=100)["connections"]["next"]["associations"][
        "largest_association_changes"]
    assert [k["key"] for k in keys] == ["b1", "b2", "t1", "b0", "t0", "t2", "nil"]
    a = dst.patterns @ np.full((8, 8), 0.01) @ src.patterns.T / dst.size  # [S_dst, S_src]
    for k in keys:  # dW x = 0.01 * sum(x) on every neuron
        want = np.abs(a[:, src.index[k["key"]]]).max()
        assert k["largest_change"] == pytest.approx(want, abs=1e-6)
        assert (want > 0.01) == (k["key"] in moved)
