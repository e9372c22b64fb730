"""asm31: the assembler and general programs (names, layout, the 2019 NVM's kind of
programs), run on both machines and against a tiny interpreter written here."""

from __future__ import annotations

import itertools
import re

import pytest

from neurovm.asm import assemble
from neurovm.blocks.machine import restack_program
from neurovm.errors import NeurovmError
from neurovm.machine import mov_name
from neurovm.nvm import NVM, compile_program
from neurovm.rvm import run_rvm
from neurovm.trace import first_divergence


def both(text: str, name: str = "t.nasm"):
    """Assemble, run the RVM and the NVM; their traces must agree. The RVM's result."""
    p = assemble(text, name)
    ref = run_rvm(p)
    got = NVM(compile_program(p)).run(batch=1, record=True).trace(0)
    assert first_divergence(ref.trace, got) is None
    return ref


# A1: two mov connections one generated name stood for were refused
CLASH = (".register x p q nil\n.register y_z p q nil\n.register x_y p q nil\n"
         ".register z p q nil\n.mov x y_z\n.mov x_y z\nmain:\n    put x p | put x_y q\n"
         "    mov y_z x | mov z x_y\n    halt\n")


def test_movs_whose_joined_names_agree_run_on_both_machines() -> None:
    ref = both(CLASH)
    assert ref.outcome == "halt"
    assert (ref.final["y_z"], ref.final["z"]) == ("p", "q")


def test_a_mov_into_a_register_named_like_the_compare_key_keeps_apart() -> None:
    """`mov y___cmk x` and `cmp x_y ...` both made `mov_x_y___cmk`."""
    text = (".register x p q nil\n.register y___cmk p q nil\n.register x_y p q nil\n"
            ".mov x y___cmk\nmain:\n    put x q | put x_y p\n    mov y___cmk x\n"
            "    cmp x_y p\n    jeq yes\n    put x nil\n    halt\nyes:\n    put x p\n    halt\n")
    ref = both(text)
    assert (ref.final["x"], ref.final["y___cmk"]) == ("p", "q")


NAMES = ["x", "y", "x_y", "y_z", "z", "x_y_z", "_x", "_", "_x_", "a__b", "a_", "jmp",
         "__hf", "hp", "__cmk", "__cmv", "x__", "y___cmk", "A", "X_Y"]


def test_mov_names_are_one_to_one() -> None:
    pairs = [(a, b) for a, b in itertools.product(NAMES, NAMES) if a != b]
    names = [mov_name(a, b) for a, b in pairs]
    assert len(set(names)) == len(pairs)


@pytest.mark.parametrize("a, b", [("obj", "jmp"), ("r0", "obj"), ("__hf", "hp"),
                                  ("__cmv", "jmp"), ("loc", "__cmk"), ("obj", "y_z")])
def test_mov_names_without_underscores_in_the_source_stay_as_they_were(a: str, b: str) -> None:
    assert mov_name(a, b) == f"mov_{a}_{b}"


def test_the_restacking_program_keeps_its_connection_names() -> None:
    movs = [c for c in restack_program(3).connections if c.kind == "mov"]
    assert movs and all(c.name == f"mov_{c.src}_{c.dst}" for c in movs)


# A2: a byte-order mark at the start of the text (what Path.read_text() leaves) was
# "unknown instruction '\ufeff.register'"; invisible characters stuck to a name
def test_a_byte_order_mark_before_the_text_is_dropped_as_the_file_reader_does() -> None:
    ref = both("\ufeff.register r0 a b nil\nmain:\n    put r0 b\n    halt\n")
    assert ref.final["r0"] == "b"


@pytest.mark.parametrize("text, where", [
    (".register r0 a b nil\nmain:\n    put r0 b\u200b\n", "t.nasm:3:13: U+200B ZERO WIDTH SPACE"),
    (".register r0 a b nil\n\ufeffmain:\n    halt\n", "t.nasm:2:1: U+FEFF ZERO WIDTH NO-BREAK SPACE"),
    (".register r0 a\u00ad b nil\nmain:\n    halt\n", "t.nasm:1:15: U+00AD SOFT HYPHEN"),
])
def test_an_invisible_character_in_code_is_named(text: str, where: str) -> None:
    with pytest.raises(NeurovmError, match="^" + re.escape(f"{where} in code: an invisible")):
        assemble(text, "t.nasm")


def test_an_invisible_character_in_a_comment_is_left_alone() -> None:
    assert both(".register r0 a b nil ; \u200b\nmain:\n    put r0 b\n").final["r0"] == "b"


# A3: an empty statement between two '|' or before the first was placed at the line's last
# token (`put r0 a||put r1 b`: column 22, the `b`)
@pytest.mark.parametrize("code, col", [("    put r0 a||put r1 b", 14), ("main: | put r0 a", 7),
                                       ("    | put r0 a | put r1 b", 5)])
def test_an_empty_statement_is_placed_at_its_bar(code: str, col: int) -> None:
    text = f".register r0 a b nil\n.register r1 a b nil\n{code}\n"
    with pytest.raises(NeurovmError, match=f"^t.nasm:3:{col}: empty statement around '\\|'$"):
        assemble(text, "t.nasm")


# A4: a directive after a label on its line was "unknown instruction '.stack'"
def test_a_directive_after_a_label_says_so() -> None:
    with pytest.raises(NeurovmError, match=r"^t.nasm:1:7: directive '.stack' after a label: "
                       "a directive stands on a line of its own$"):
        assemble("main: .stack 3\n    halt\n", "t.nasm")
