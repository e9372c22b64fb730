"""The Adam part of a training checkpoint (``ckpt["adam"]``, torch's ``Adam.state_dict()``)
and its checks: the parameter groups hold the trainable tensors in order, with exactly the
settings a run of the checkpoint's config makes (the learning rates of ``--lr``,
``--lr-scale`` and ``--lr-per-connection``, Adam's default betas, eps and weight decay, and
none of its other switches: ``maximize`` would train to lower the reward, ``amsgrad`` needs
moments the state lacks); the moments are dense, finite tensors of the weights' shapes, and
the steps counts. A resumed run takes all of it from the checkpoint, so whatever differs
from what this version writes is refused in one NeurovmError line.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import torch

from neurovm.errors import NeurovmError, show
from neurovm.experiments.train_config import TrainConfig
from neurovm.experiments.tuning import param_groups

# the checkpoint's schema helpers (neurovm.experiments.checkpoint uses them too)


def _fail(source: str, what: str) -> NeurovmError:
    return NeurovmError(f"{source}: not a valid neurovm checkpoint: {what}")


def _int(x: Any, lo: int, hi: int) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, bool) and lo <= x <= hi


def _is_tensor(x: Any) -> bool:
    return isinstance(x, torch.Tensor)


def _check_settings(groups: list, cfg: TrainConfig, nvm, trainable: list[str],
                    source: str) -> None:
    """Every group's settings (all but ``params``) as a fresh run of ``cfg`` makes them."""
    params = {c: nvm.weights[c].detach().clone().requires_grad_(True) for c in trainable}
    fresh = torch.optim.Adam(param_groups(cfg, params), lr=cfg.lr).state_dict()["param_groups"]
    if len(fresh) != len(groups):
        raise _fail(source, f"adam has {len(groups)} parameter groups, the config's learning "
                            f"rates make {len(fresh)}")
    for g, want in zip(groups, fresh):
        for k in sorted(set(g) | set(want) - {"params"}):
            if k == "params":
                continue
            if k not in want:
                raise _fail(source, f"adam's parameter group has the unknown setting {show(k)}")
            if k not in g and want[k] in (False, None):  # a switch an older torch lacked
                continue
            got = g.get(k)
            if k == "betas" and isinstance(got, (list, tuple)):
                got = tuple(got)
            if got != want[k] or type(got) is not type(want[k]):
                raise _fail(source, f"adam's {k} is {show(got)}, a run of its config has "
                                    f"{show(want[k])}")


def check_adam(adam: Any, trainable: list[str], nvm, cfg: TrainConfig, iteration: int,
               source: str) -> None:
    """Raise one NeurovmError line for the first thing wrong with ``adam`` (see the module
    docstring)."""
    if not isinstance(adam, dict) or set(adam) != {"state", "param_groups"}:
        raise _fail(source, "adam is not an Adam optimizer's state_dict")
    groups, state = adam["param_groups"], adam["state"]
    n = len(trainable)
    # one group (the paper's single rate) or one per connection (--lr-per-connection,
    # --lr-scale): either way the groups hold the n trainable tensors in order
    if (not isinstance(groups, list) or not groups
            or not all(isinstance(g, dict) and isinstance(g.get("params"), list) for g in groups)
            or [p for g in groups for p in g["params"]] != list(range(n))):
        raise _fail(source, f"adam's parameter groups do not hold the {n} trainable tensors")
    for g in groups:
        for k in ("lr", "eps", "weight_decay"):
            if not (isinstance(g.get(k), numbers.Real) and math.isfinite(g[k]) and g[k] >= 0):
                raise _fail(source, f"adam's {k} is {show(g.get(k))}")
        betas = g.get("betas")
        if not (isinstance(betas, (list, tuple)) and len(betas) == 2
                and all(isinstance(b, numbers.Real) and 0 <= b < 1 for b in betas)):
            raise _fail(source, f"adam's betas are {show(betas)}")
    _check_settings(groups, cfg, nvm, trainable, source)
    if not isinstance(state, dict) or any(not _int(k, 0, n - 1) for k in state):
        raise _fail(source, "adam's state is not keyed by the trainable tensors")
    # (an empty state is no damage: a connection no episode recalled got no gradient, and
    # Adam keeps no moments for it; fuzz26 A2: `--trainable next` on 2 blocks was refused)
    seen: set[int] = set()  # the moments' memories
    for k, s in state.items():
        shape = tuple(nvm.weights[trainable[k]].shape)
        if not isinstance(s, dict) or set(s) - {"step", "exp_avg", "exp_avg_sq"} \
                or not {"step", "exp_avg", "exp_avg_sq"} <= set(s):
            raise _fail(source, f"adam's state of {trainable[k]} lacks step/exp_avg/exp_avg_sq")
        for m in ("exp_avg", "exp_avg_sq"):
            if not _is_tensor(s[m]) or s[m].layout != torch.strided or tuple(s[m].shape) != shape:
                raise _fail(source, f"adam's {m} of {trainable[k]} does not have shape "
                                    f"{list(shape)}")
            if not s[m].is_floating_point() or not bool(torch.isfinite(s[m]).all()):
                raise _fail(source, f"adam's {m} of {trainable[k]} holds NaN or infinite values")
            if s[m].dtype != nvm.weights[trainable[k]].dtype or s[m].requires_grad:
                raise _fail(source, f"adam's {m} of {trainable[k]} is not a plain tensor of "
                                    "the weights' dtype")
            # (ckpt32 X1: Adam updates the moments in place: a broadcast view made the resume
            # a traceback, two moments on one memory a silently different run)
            if not s[m].is_contiguous() or s[m].untyped_storage().data_ptr() in seen:
                raise _fail(source, f"adam's {m} of {trainable[k]} is not a tensor of its own "
                                    "(a view or a memory shared with another moment)")
            seen.add(s[m].untyped_storage().data_ptr())
        if bool((s["exp_avg_sq"] < 0).any()):
            raise _fail(source, f"adam's exp_avg_sq of {trainable[k]} holds negative values")
        step = s["step"]
        if _is_tensor(step):  # torch keeps a 0-dim tensor (fuzz15: [1] was let through)
            if step.dim() != 0:
                raise _fail(source, f"adam's step of {trainable[k]} is a tensor of shape "
                                    f"{list(step.shape)}, not a count")
            if step.dtype not in (torch.float32, torch.float64):  # (ckpt32 X2: torch counts
                # on in the tensor's own dtype: uint8 wrapped to 0, float16 stuck at 2048)
                raise _fail(source, f"adam's step of {trainable[k]} is a tensor of dtype "
                                    f"{str(step.dtype).removeprefix('torch.')}, not torch's "
                                    "float32 count")
            if step.untyped_storage().data_ptr() in seen:  # (X1: counted on in place too)
                raise _fail(source, f"adam's step of {trainable[k]} shares its memory with "
                                    "another tensor of adam's state")
            seen.add(step.untyped_storage().data_ptr())
            step = step.item()
        most = iteration * max(1, cfg.ppo_epochs if cfg.algo == "ppo" else 1)
        if isinstance(step, bool) or not (isinstance(step, numbers.Real) and math.isfinite(step)
                                          and step == int(step) and 1 <= step <= most):
            # (fuzz19 A1: step 0 beside moments: torch makes a state in its first step and
            # counts it, so a kept state has 1 or more; a resume restarted the bias correction)
            raise _fail(source, f"adam's step of {trainable[k]} is {show(step)}, not a count "
                                f"from 1 to the {most} Adam steps of {iteration} iterations")


def reorder_adam(adam: dict, saved: tuple[str, ...], order: tuple[str, ...]) -> dict:
    """``adam`` (a state_dict over the connections ``saved``, in that order; checked by
    :func:`check_adam`) over the same connections in ``order``: a checkpoint of a version
    that kept ``--trainable`` in the order typed, resumed by one that keeps one order."""
    if tuple(saved) == tuple(order):
        return adam
    old = [list(saved).index(c) for c in order]  # new index j holds old index old[j]
    state = {j: adam["state"][i] for j, i in enumerate(old) if i in adam["state"]}
    groups = adam["param_groups"]
    if len(groups) == 1:  # one rate: the group lists every tensor, 0..n-1 either way
        return {"state": state, "param_groups": groups}
    return {"state": state,
            "param_groups": [{**groups[i], "params": [j]} for j, i in enumerate(old)]}
