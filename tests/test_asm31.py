"""asm31: the assembler and general programs (names, layout, the 2019 NVM's kind of
programs), run on both machines and against a tiny interpreter written here."""

from __future__ import annotations

import itertools
import random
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
    assert movs and all(c.name == mov_name(c.src, c.dst) == f"mov_{c.src}_{c.dst}" for c in movs)


# A2: a byte-order mark at the start of the text (what Path.read_text() leaves) was
# "unknown instruction '\ufeff.register'"; invisible characters stuck to a name
def test_a_byte_order_mark_before_the_text_is_dropped_as_the_file_reader_does() -> None:
    ref = both("\ufeff.register r0 a b nil ; \u200b in a comment\nmain:\n    put r0 b\n")
    assert ref.final["r0"] == "b"


@pytest.mark.parametrize("text, where", [
    (".register r0 a b nil\nmain:\n    put r0 b\u200b\n", "t.nasm:3:13: U+200B ZERO WIDTH SPACE"),
    (".register r0 a b nil\n\ufeffmain:\n    halt\n", "t.nasm:2:1: U+FEFF ZERO WIDTH NO-BREAK SPACE"),
    (".register r0 a\u00ad b nil\nmain:\n    halt\n", "t.nasm:1:15: U+00AD SOFT HYPHEN"),
])
def test_an_invisible_character_in_code_is_named(text: str, where: str) -> None:
    with pytest.raises(NeurovmError, match="^" + re.escape(f"{where} in code: an invisible")):
        assemble(text, "t.nasm")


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


# The oracle: a tiny interpreter of the language (no heap, no input), and random programs of
# the 2019 NVM's kind (loops by backward jumps, comparisons, nested calls, push/pop around
# calls, rin, a plastic table) over registers whose joined names collide (A1).
class Fault(Exception):
    pass


def parse_mini(text: str):
    regs, conns, mem, code, labels, depth = {}, {}, {}, [], {}, 32
    for raw in text.splitlines():
        t = raw.split(";")[0].split()
        if not t:
            continue
        if t[0] == ".register":
            regs[t[1]] = "nil" if "nil" in t[2:] else t[2]  # (else its first symbol)
        elif t[0] == ".connection":
            conns[t[1]] = (t[2], t[3], t[t.index("default") + 1] if "default" in t else None)
            mem[t[1]] = {}
        elif t[0] == ".memory":
            mem[t[1]][t[2]] = t[3]
        elif t[0] == ".stack":
            depth = int(t[1])
        elif t[0].endswith(":"):
            labels[t[0][:-1]] = len(code)
        elif not t[0].startswith("."):
            code.append([s.split() for s in " ".join(t).split("|")])
    return regs, conns, mem, code, labels, depth


def mini_run(text: str, budget: int = 3000):
    """``(outcome, registers)``: halt, fault or limit (after ``budget`` instructions)."""
    regs, conns, mem, code, labels, depth = parse_mini(text)
    regs["jmp"] = "nil"
    stack: list[tuple] = []
    pc = labels.get("main", 0)

    def frame(f) -> None:
        if len(stack) >= depth:
            raise Fault("stack overflow")
        stack.append(f)

    for _ in range(budget):
        if pc >= len(code) or code[pc][0][0] == "halt":
            return "halt", regs
        (op, *a), n = code[pc][0], pc + 1
        if op in ("mov", "put", "recall", "store", "nop"):
            new, stores = {}, []
            for o, *x in code[pc]:  # every statement reads the registers before the tick
                if o in ("mov", "put"):
                    new[x[0]] = regs[x[1]] if o == "mov" else x[1]
                elif o in ("recall", "store"):
                    src, dst, default = conns[x[0]]
                    if o == "store":
                        stores.append((x[0], regs[src], regs[dst]))
                    elif (v := mem[x[0]].get(regs[src], default)) is None:
                        raise Fault("unbound key")
                    else:
                        new[dst] = v
            regs.update(new)
            for c, k, v in stores:
                mem[c][k] = v
        elif op in ("jmp", "call"):
            if op == "call":
                frame(("ret", n))
            n = labels[a[0]]
        elif op == "rin" or op == "ret":
            if op == "rin":
                frame(("firmware",))
                stack.pop()
            if op == "ret" or regs["jmp"] == "nil":
                if not stack or stack[-1][0] != "ret":
                    raise Fault("no call frame on top")
                n = stack.pop()[1]
        elif op == "push":
            frame(("reg", a[0], regs[a[0]]))
        elif op == "pop":
            if not stack or stack[-1][:2] != ("reg", a[0]):
                raise Fault("pop of another frame")
            regs[a[0]] = stack.pop()[2]
        elif op == "cmp":
            regs["jmp"] = "eq" if regs[a[0]] == regs.get(a[1], a[1]) else "ne"
        elif op in ("jeq", "jne") and (regs["jmp"] == "eq") == (op == "jeq"):
            n = labels[a[0]]
        pc = n
    return "limit", regs


def random_program(seed: int, regs: list[str], syms: list[str]) -> str:
    rnd = random.Random(seed)
    a0, a1, a2, a3 = regs
    out = [*(f".register {r} {' '.join(syms)}" for r in regs), ".register c c0 c1 c2 c3 nil",
           f".mov {' '.join(regs)} jmp", f".connection f {a0} {a1} default nil",
           f".memory f {syms[0]} {syms[1]}", f".memory f {syms[1]} {syms[2]}",
           f".connection g {a1} {a2} default {syms[0]}",
           f".connection t {a2} {a3} plastic default nil", ".connection dec c c default nil",
           ".memory dec c3 c2", ".memory dec c2 c1", ".memory dec c1 c0"]
    if seed % 3 == 0:
        out.append(f".stack {seed % 4 + 1}")
    count = itertools.count()

    def block(sub: int) -> list[str]:
        lines = []
        for _ in range(rnd.randint(1, 8)):
            k, (a, b), callee = rnd.random(), rnd.sample(regs, 2), rnd.randint(sub + 1, 3)
            if k < 0.3:
                lines.append(rnd.choice([f"    put {a} {rnd.choice(syms)}", f"    mov {a} {b}",
                                         f"    mov {a} {b} | put {b} {rnd.choice(syms)}"]))
            elif k < 0.45:
                lines.append(rnd.choice(["    recall f", "    recall g", "    recall t",
                                         "    store t", "    recall f | store t", "    nop"]))
            elif k < 0.6:
                lab = f"L{next(count)}"
                lines += [f"    cmp {a} {rnd.choice(regs + syms[:3])}",
                          f"    {rnd.choice(['jeq', 'jne'])} {lab}",
                          f"    put {b} {rnd.choice(syms)}", f"{lab}:"]
            elif k < 0.7 and callee < 3:
                lines.append(f"    call sub{callee}")
            elif k < 0.8:
                lines += [f"    push {a}", f"    put {a} {rnd.choice(syms)}",
                          *([f"    call sub{callee}"] if callee < 3 else []), f"    pop {a}"]
            elif k < 0.87 and sub >= 0:
                lines += [f"    mov jmp {a}", "    rin"]
            else:
                lab = f"L{next(count)}"
                lines += [f"    put c c{rnd.randint(1, 3)}", f"{lab}:", f"    mov {a} {b}",
                          "    recall dec", "    cmp c c0", f"    jne {lab}"]
        return lines

    out += ["main:", f"    mov {a1} {a0} | mov {a3} {a2}", *block(-1), "    halt"]
    for i in range(3):
        out += [f"sub{i}:", *block(i), "    ret"]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("seed", range(24))
def test_random_programs_agree_with_the_oracle_on_both_machines(seed: int) -> None:
    text = random_program(seed, ["x", "y_z", "x_y", "z"], ["s0", "s1", "s_1", "nil"])
    ref = both(text, f"r{seed}.nasm")
    try:
        outcome, regs = mini_run(text)
    except Fault:
        outcome, regs = "fault", {}
    assert ref.outcome == outcome or outcome == "limit"
    if outcome == "halt":
        assert {r: ref.final[r] for r in regs} == regs


# A5: a run stopped after one tick said "no halt within 1 ticks" (RVM, NVM, recorded or not)
def test_a_one_tick_limit_says_tick() -> None:
    p = assemble(CLASH, "t.nasm")
    nvm = NVM(compile_program(p))
    messages = {run_rvm(p, max_ticks=1).message, nvm.run(batch=1, max_ticks=1).result(0).message,
                nvm.run(batch=1, max_ticks=1, record=True).trace(0).message}
    assert messages == {"no halt within 1 tick"}


@pytest.mark.parametrize("src, dst", [(1, "x"), ("x", None), ("", "x"), (b"x", "y")])
def test_mov_name_refuses_what_is_no_register_name(src, dst) -> None:
    with pytest.raises(ValueError if src == "" else TypeError,
                       match=r"^mov_name: (src|dst) must be a register name"):
        mov_name(src, dst)
