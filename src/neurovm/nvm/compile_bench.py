"""Compile time against program length (printed by ``neurovm bench``, never asserted).

A straight-line program of ``A`` addresses alternates literal puts and movs; compiling it is
dominated by the ``A``-by-``A`` program memories (``inc``, ``exe``) on the ipt layer.
"""

from __future__ import annotations

import resource
import time

import torch

from neurovm.asm import assemble
from neurovm.nvm.compile import build_bytes, compile_program

LENGTHS = (500, 1000, 2000)


def straight_line_source(addresses: int) -> str:
    """A program of exactly ``addresses`` program addresses (the appended halt included)."""
    body = []
    for i in range(addresses - 1):
        body.append(("    put a x", "    mov b a", "    put a y | put b nil")[i % 3])
    return ".register a x y nil\n.register b x y nil\n.mov a b\nmain:\n" + "\n".join(body) + "\n"


def compile_figure(addresses: int, seed: int = 0, max_build_bytes: int | None = None) -> dict:
    """Seconds to assemble and to compile one straight-line program, and its memory."""
    t0 = time.perf_counter()
    program = assemble(straight_line_source(addresses), f"straight_{addresses}.nasm")
    t1 = time.perf_counter()
    with torch.no_grad():
        compiled = compile_program(program, seed=seed, max_build_bytes=max_build_bytes)
    t2 = time.perf_counter()
    assert len(program.code) == addresses
    held = 8 * (compiled.exe.numel() + sum(w.numel() for w in compiled.weights.values())
                + sum(c.patterns.size for c in compiled.codecs.values()))
    return {
        "addresses": addresses,
        "ipt_neurons": compiled.sizes["ipt"],
        "assemble_s": round(t1 - t0, 3),
        "compile_s": round(t2 - t1, 3),
        "estimated_bytes": build_bytes(program)[0],
        "held_bytes": held,  # what the compiled network keeps (weights, exe, codecs)
        "max_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,  # process peak
    }


def compile_figures(lengths=LENGTHS, seed: int = 0, max_build_bytes: int | None = None) -> dict:
    """``{"compile": [figure per length]}`` for the bench command."""
    return {"compile": [compile_figure(n, seed, max_build_bytes) for n in lengths]}
