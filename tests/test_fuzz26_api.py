"""fuzz26 A9, A10, A11, A13: bad input to the assembler and public calls is refused with a
message naming it, not taken or failed on inside Python, numpy, torch or PIL."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import torch

from clihelp import ROOT, assert_one_line_error, invoke


def test_a_form_feed_or_vertical_tab_in_code_is_refused(tmp_path: Path) -> None:
    """A9: `a<FF>b` declared the symbols a and b, `put<FF>r b` ran as `put r b`; in a
    comment they stay allowed, as U+00A0 does."""
    from neurovm.asm.assembler import assemble
    from neurovm.rvm import run_rvm

    for ch, name in (("\f", "U+000C FORM FEED"), ("\v", "U+000B VERTICAL TAB")):
        path = tmp_path / "a9.nasm"
        path.write_text(f".register r a{ch}b\nmain:\n put r a\n halt\n")
        assert_one_line_error(*invoke("asm", str(path))[::2], "a9.nasm:1:14:", name, "in code")
        path.write_text(f".register r a b\nmain:\n put{ch}r b\n halt\n")
        assert_one_line_error(*invoke("asm", str(path))[::2], "a9.nasm:3:5:", name)
        p = assemble(f".register r a b ; a{ch}comment\nmain:\n put r b\n halt\n", "c.nasm")
        assert run_rvm(p).final["r"] == "b"


@pytest.fixture(scope="module")
def echo():
    from neurovm.asm import assemble_file
    from neurovm.nvm import NVM, compile_program

    return NVM(compile_program(assemble_file(str(ROOT / "examples" / "echo.nasm"))))


def test_a_batch_s_inputs_that_are_a_function_or_a_generator(echo) -> None:
    """A10: "object of type 'function' has no len()"; a generator of per-instance sources is
    taken as their list."""
    with pytest.raises(TypeError, match="inputs: a function is one source: for a batch of 2"):
        echo.run(2, inputs=lambda tick, reg: "eof")
    with pytest.raises(TypeError, match="inputs: one source per instance expected for a batch"
                                        " of 2, got int"):
        echo.run(2, inputs=5)
    with pytest.raises(ValueError, match="inputs: one source .* per instance expected"):
        echo.run(2, inputs=iter([["eof"]]))
    run = echo.run(2, inputs=(x for x in [["eof"], ["eof"]]))
    assert run.outcome == echo.run(2, inputs=[["eof"], ["eof"]]).outcome == ["halt", "halt"]


def test_weights_must_be_dense_real_floating_point_tensors(echo) -> None:
    """A11: sparse and meta tensors failed inside torch, complex and bool ones ran."""
    W = echo.weights["inc"]
    for w, got in ((W.to_sparse(), "sparse_coo"), (torch.empty(W.shape, device="meta"), "meta"),
                   (W.to(torch.complex64), "complex64"), (W > 0, "bool")):
        with pytest.raises(TypeError, match=re.escape("weights['inc'] must be a dense real "
                                                      "floating-point tensor, got") + f".*{got}"):
            echo.run(1, inputs=["eof"], weights={"inc": w})
    assert echo.run(1, inputs=["eof"], weights={"inc": W.double()}).outcome == ["halt"]


def test_public_block_helpers_name_a_bad_argument() -> None:
    """A13: raw AttributeError/TypeError, or nonsense taken (a str as towers, 11 bases)."""
    from neurovm.blocks.machine import (
        blocks_machine,
        problem_memories,
        restack_program,
        towers_from_memory,
    )
    from neurovm.blocks.problem import format_problem, format_towers, symbolic_distance

    cases = [
        (lambda: format_problem(5), TypeError, "problem must be a Problem, got 5"),
        (lambda: format_towers(None), TypeError, "towers must be a list of towers"),
        (lambda: format_towers([["b0"], "b1"]), TypeError, "towers[1] must be a list of block"),
        (lambda: symbolic_distance(None, None), TypeError, "must be a list of towers"),
        (lambda: symbolic_distance([["b0", "b1"]], "xx"), TypeError,
         "final_towers must be a list of towers (lists of block names), got 'xx'"),
        (lambda: blocks_machine(11), ValueError, "num_bases must be at most 10"),
        (lambda: restack_program(2, 7), ValueError, "max_height must be at most 6"),
        (lambda: restack_program(2, [3]), TypeError, "max_height must be an integer"),
        (lambda: towers_from_memory(None, 2, 3), TypeError, "obj_at must be a dict"),
        (lambda: problem_memories(5), TypeError, "problem must be a Problem, got 5"),
    ]
    for call, kind, needle in cases:
        with pytest.raises(kind, match=re.escape(needle)):
            call()
    assert symbolic_distance([["b0", "b1"]], [("b0", "b1")]) == 0
    assert towers_from_memory({"l0_0": "b0"}, 2, 3) == [["b0"], []]


def test_public_sim_helpers_name_a_bad_argument(tmp_path: Path) -> None:
    """A13: numpy's and PIL's errors, and a blank strip for no towers."""
    from neurovm.sim.perturb import draw, parse_world
    from neurovm.sim.render import towers_strip, write_image

    for joints in (0, -1):
        with pytest.raises(ValueError, match=f"joints must be at least 1, got {joints}"):
            draw(parse_world("hard"), 0, joints=joints)
    with pytest.raises(TypeError, match="image must be a uint8 array .*, got float64"):
        write_image(tmp_path / "x.png", np.full((2, 2, 3), 0.5), ".png")
    assert not (tmp_path / "x.png").exists()
    with pytest.raises(ValueError, match="towers_strip needs start_towers or goal_towers"):
        towers_strip(None, None, 64)
    with pytest.raises(TypeError, match="goal_towers must be a list of towers"):
        towers_strip([["b0"]], "b0", 64)
    assert towers_strip([["b0"]], None, 64).shape == (64, 64, 3)
