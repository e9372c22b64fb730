"""The assembler: every user error names FILE:LINE:COL; addresses, pads and the listing."""

from __future__ import annotations

import re

import pytest

from neurovm.asm import assemble, assemble_file
from neurovm.errors import NeurovmError

HEAD = """\
.register a x y nil
.register b x nil
.register r0
.mov r0 a
.connection f a b default nil
.connection p a b plastic
main:
"""  # 7 lines: the code of each case starts on line 8

#: (case, source after HEAD, line, column, what the message says)
# fmt: off
ERRORS = [
    ("unknown register", "    put c x\n", 8, 9, "unknown register 'c'"),
    ("unknown register as mov source", "    nop\n    mov r0 zz\n", 9, 12, "unknown register 'zz'"),
    ("unknown connection", "    recall g\n", 8, 12, "unknown connection 'g'"),
    ("unknown routine", "    nop\n    nop\n    call nowhere\n", 10, 10,
     "unknown routine 'nowhere'"),
    ("duplicate label", "    nop\nmain:\n    nop\n", 9, 1,
     "duplicate label 'main' (first defined at line 7)"),
    ("duplicate label after code", "f2: nop\n  f2:  nop\n", 9, 3, "duplicate label 'f2'"),
    ("mov between unconnected registers", "    mov b a\n", 8, 5,
     "no mov connection from 'a' to 'b'"),
    ("literal not a symbol of the register", "    put a z\n", 8, 11,
     "literal 'z' is not a symbol of register 'a'"),
    ("literal of no register into general purpose", "    put r0 q\n", 8, 12,
     "literal 'q' is not a symbol of any register"),
    ("unknown instruction", "    jump main\n", 8, 5, "unknown instruction 'jump'"),
    ("store into a non-plastic connection", "    store f\n", 8, 11,
     "connection 'f' is not plastic"),
    ("two writes to one register in one tick", "    put a x | recall f | mov a r0\n", 8, 26,
     "register 'a' is written twice in one tick"),
    ("two writes via a recall", "    recall f | put b x\n", 8, 16, "register 'b' is written twice"),
    ("one connection twice in one tick", "    recall p | store p\n", 8, 22,
     "connection 'p' used twice in one tick"),
    ("control op in a compound tick", "    put a x | call main\n", 8, 15,
     "'call' cannot share a tick"),
    ("empty statement around |", "    put a x |\n", 8, 13, "empty statement around '|'"),
    ("bad directive", ".regster q a\n", 8, 1, "unknown directive '.regster'"),
    ("codec too small", "    nop\n.codec a 2\n", 9, 10,
     "codec too small: register 'a' has 3 symbols but size 2; use a size of at least 4"),
    ("codec not a power of two", ".codec a 6\n", 8, 10,
     "codec size 6 of register 'a' is not a power of two"),
    ("codec of an unknown register", ".codec qq 4\n", 8, 8, "unknown register 'qq'"),
    ("codec size not an integer", ".codec a four\n", 8, 10, "expected an integer, got 'four'"),
    ("wrong arity: mov with one operand", "    mov r0\n", 8, 5, "usage: mov DST SRC"),
    ("wrong arity: recall with two", "    recall f p\n", 8, 14, "usage: recall CONNECTION"),
    ("wrong arity: ret with one", "    ret a\n", 8, 9, "usage: ret"),
    ("wrong arity: push with none", "    push\n", 8, 5, "usage: push REGISTER"),
    ("wrong arity: directive", ".memory f x\n", 8, 1, "usage: .memory CONNECTION KEY VALUE"),
    ("connection to an unknown register", ".connection h a q\n", 8, 17,
     "connection 'h': unknown register 'q'"),
    ("memory of an unknown connection", ".memory zz x x\n", 8, 9,
     "memory: unknown connection 'zz'"),
    ("memory key not a symbol", ".memory f q x\n", 8, 11,
     "memory key 'q' is not a symbol of register 'a'"),
    ("bad .connection option", ".connection h a b sticky\n", 8, 19,
     "unexpected 'sticky' in .connection"),
    ("a connection's default twice", ".connection h a b default x default y\n", 8, 29,
     "'default' given twice in .connection"),
    ("plastic twice", ".connection h a b plastic plastic\n", 8, 27,
     "'plastic' given twice in .connection"),
    ("program uses a machine register", "    put ipt 0\n", 8, 9,
     "register 'ipt' is the machine's own"),
    ("mov to itself", "    mov a a\n", 8, 11, "mov from a register to itself"),
    ("stack depth not an integer", ".stack deep\n", 8, 8, "expected an integer, got 'deep'"),
    ("stack depth zero", ".stack 0\n", 8, 8, "stack depth must be >= 1, got 0"),
    ("label with a space before ':'", "loop : nop\n", 8, 6, "no space allowed before ':'"),
    ("label starting with a digit", "1st: nop\n", 8, 1, "bad label name '1st'"),
    ("label with a dash", "stl-not: nop\n", 8, 1, "bad label name 'stl-not'"),
    # the rin firmware's own labels: a user routine by that name was silently replaced
    ("firmware label", "    nop\n  __yes_nil: nop\n", 9, 3, "label '__yes_nil' is reserved"),
    # a recall into ipt would collide with the tick's own `inc` (the NVM would sum the two)
    ("recall into ipt", ".connection jump a ipt\n    put a x\n    recall jump\n", 10, 12,
     "connection 'jump' writes 'ipt'"),
    # the instruction set of issue 12
    ("jmp to an unknown label", "    jmp nowhere\n", 8, 9,
     "unknown label 'nowhere' (neither a label nor a register)"),
    ("jmp with two operands", "    jmp main main\n", 8, 14, "usage: jmp LABEL|REGISTER"),
    ("jmp through a machine register", "    jmp ipt\n", 8, 9, "register 'ipt' is the machine's own"),
    ("call through an unknown register", "    call zz\n", 8, 10, "unknown routine 'zz'"),
    ("label and register with one name", "a: nop\n    jmp a\n", 9, 9,
     "'a' is both a label and a register"),
    ("cmp with one operand", "    cmp a\n", 8, 5, "usage: cmp REGISTER REGISTER|SYMBOL"),
    ("cmp of an unknown register", "    cmp zz a\n", 8, 9, "unknown register 'zz'"),
    ("cmp with a symbol the register lacks", "    cmp a zz\n", 8, 11,
     "'zz' is neither a register nor a symbol of register 'a'"),
    ("cmp with a bad literal", "    cmp a x,y\n", 8, 11, "bad literal 'x,y'"),
    ("cmp in a compound tick", "    put a x | cmp a b\n", 8, 15, "'cmp' cannot share a tick"),
    ("jeq to an unknown label", "    jeq nowhere\n", 8, 9, "unknown label 'nowhere'"),
    ("jne without a label", "    jne\n", 8, 5, "usage: jne LABEL"),
    ("flag register without eq", ".register jmp x nil\n    cmp a b\n", 9, 5,
     "'cmp' needs symbols 'eq' and 'ne' in register 'jmp'"),
    ("heap instruction without a heap", "    alloc\n", 8, 5,
     "'alloc' needs a heap; declare one with .heap SIZE"),
    ("heap instruction with an operand", ".heap 4\n    rem a\n", 9, 9, "usage: rem"),
    ("heap declared twice", ".heap 4\n.heap 4\n", 9, 1, "the heap is declared twice"),
    ("heap of size zero", ".heap 0\n", 8, 7, "heap size must be >= 1"),
    ("one heap connection twice in a tick", ".heap 4\n    rem | mem\n", 9, 11,
     "'mem' uses heap connection '__heap' a second time"),
    ("two heap moves in one tick", ".heap 4\n    nxt | prv\n", 9, 11, "register 'hp' is written twice"),
    ("in without a register", "    in\n", 8, 5, "usage: in REGISTER"),
    ("in of an unknown register", "    in zz\n", 8, 8, "unknown register 'zz'"),
    ("two ins in one tick", "    in a | in b\n", 8, 12, "only one 'in' per tick"),
    ("program at an unknown label", ".program p nowhere\n", 8, 12,
     "unknown label 'nowhere' for program 'p'"),
    ("program preset not a symbol", ".program p main a=zz\n", 8, 17,
     "preset 'zz' is not a symbol of register 'a'"),
    ("program preset of an unknown register", ".program p main q=x\n", 8, 17,
     "unknown register 'q' in a preset"),
    ("program preset without =", ".program p main a\n", 8, 17, "expected REGISTER=SYMBOL"),
    ("program declared twice", ".program p main\n.program p main\n", 9, 10,
     "program 'p' declared twice"),
    ("random codec factor not a number", ".codec a random xq\n", 8, 17, "expected a factor like x8"),
    ("random codec of size zero", ".codec a random 0\n", 8, 17, "codec size must be >= 1"),
    ("random codec factor infinite", ".codec a random xinf\n", 8, 17, "expected a factor like x8"),
    ("random codec factor past a float", ".codec a random x1e400\n", 8, 17,
     "expected a factor like x8"),
    ("random codec factor too large", ".codec a random x1e300\n", 8, 17,
     "size factor must be > 0 and at most 1000000"),
    ("random codec factor under a neuron", ".codec a random x0.0001\n", 8, 17,
     "is under 0.001 neurons per symbol"),
    ("codec given twice", ".codec a 8\n.codec a 16\n", 9, 8,
     "the codec of 'a' is already set at line 8"),
    ("codec size with 1300 digits", ".codec a 1" + "0" * 1300 + "\n", 8, 10,
     "has more than 12 digits"),
    ("stack depth of 400 digits", ".stack " + "9" * 400 + "\n", 8, 8, "has more than 12 digits"),
    ("integer with an underscore", ".codec a 1_6\n", 8, 10, "expected an integer, got '1_6'"),
    ("integer in another script's digits", ".stack \u0663\u0662\n", 8, 8,
     "expected an integer"),
    ("vector with an empty item", ".real j 3\n.connection v a j\n.memory v x [1,,2]\n", 10, 13,
     "bad vector '[1,,2]'"),
    ("register name reserved for the machine", ".register __k x\n", 8, 11,
     "register name '__k' is reserved"),
]
# fmt: on


@pytest.mark.parametrize("case, code, line, col, message", ERRORS, ids=[e[0] for e in ERRORS])
def test_error_names_file_line_col(case: str, code: str, line: int, col: int, message: str) -> None:
    with pytest.raises(NeurovmError) as info:
        assemble(HEAD + code, "prog.nasm")
    text = str(info.value)
    assert text.startswith(f"prog.nasm:{line}:{col}: "), text
    assert message in text
    assert "\n" not in text  # the CLI prints it on one line


def test_lines_end_only_at_line_breaks() -> None:
    """A form feed, vertical tab, U+2028 or NEL inside a comment is part of the comment (it
    does not end the line and run the rest as code), and later line numbers stay the
    editor's."""
    from neurovm.rvm import run_rvm

    for sep in ("\x0c", "\x0b", "\u2028", "\u2029", "\x85", "\x1c"):
        p = assemble(f".register a p q nil\nmain:\n    put a p   ; set a{sep} put a q\n    halt\n",
                     "ff.nasm")
        assert run_rvm(p).final["a"] == "p", repr(sep)
        with pytest.raises(NeurovmError, match=r"^ff\.nasm:3:13: literal 'zz'"):
            assemble(f".register a p q nil\n; note{sep}more\nmain: put a zz\n", "ff.nasm")
    for end in ("\r\n", "\r"):  # the line breaks of other systems still are
        p = assemble(end.join([".register a p q nil", "main:", "    put a q", "    halt", ""]), "c.nasm")
        assert run_rvm(p).final["a"] == "q"


def test_a_unicode_space_in_code_is_refused_not_taken_as_a_separator() -> None:
    """fuzz21 C3: `.register r<U+00A0>x a b` declared `r` with the symbols x a b (a zero-width
    space was refused); tokens part at ASCII spaces and tabs only, in comments anything goes."""
    from neurovm.rvm import run_rvm

    for space, name in (("\u00a0", "U+00A0 NO-BREAK SPACE"), ("\u3000", "U+3000 IDEOGRAPHIC SPACE"),
                        ("\u2009", "U+2009 THIN SPACE")):
        with pytest.raises(NeurovmError, match=re.escape(f"u.nasm:1:12: {name} in code: sep")):
            assemble(f".register r{space}x a b\nmain: put r a\n halt\n", "u.nasm")
    p = assemble(".register r x a b\t; a\u00a0comment\nmain:\tput\tr a\n halt\n", "t.nasm")
    assert run_rvm(p).final["r"] == "a"


def test_the_machine_pointers_in_a_mov_or_preset_are_named_so() -> None:
    """fuzz21 C7: `.mov r ipt` said "a directive names only registers the lines above it
    declare", as if a line could declare ipt."""
    with pytest.raises(NeurovmError, match="'ipt' is the machine's instruction pointer"):
        assemble(".register r a b\n.mov r ipt\nmain: halt\n", "m.nasm")
    with pytest.raises(NeurovmError, match="'spt' is the machine's stack pointer"):
        assemble(".register r a b\n.mov spt r\nmain: halt\n", "m.nasm")
    with pytest.raises(NeurovmError, match="unknown register 'ipt' in a preset .the machine's "):
        assemble(".register r a b\n.program p main ipt=main\nmain: halt\n", "m.nasm")


def test_a_program_in_another_encoding_is_named_so(tmp_path) -> None:
    """fuzz20 C4: a Latin-1 byte in a comment was "not a text file"."""
    f = tmp_path / "latin1.nasm"
    f.write_bytes(b".register r0 a b\nstart: ; caf\xe9\n    put r0 a\n    halt\n")
    with pytest.raises(NeurovmError, match=r"latin1\.nasm: not UTF-8 text \(byte 0xe9 at line 2\)"):
        assemble_file(f)
    f.write_bytes(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\xff")
    with pytest.raises(NeurovmError, match=r"latin1\.nasm: not a text file$"):
        assemble_file(f)


def test_an_endless_program_file_is_refused(tmp_path) -> None:
    with pytest.raises(NeurovmError, match=r"^/dev/zero: larger than 64 MiB; not a program file"):
        assemble_file("/dev/zero")


def test_a_program_of_too_many_lines_is_refused_before_it_is_parsed(monkeypatch) -> None:
    """fuzz18 B5: a million-line program took 70 s and 1.4 GB before the NVM's build-limit
    refusal. Lines are counted as the tokenizer counts them (\\n, \\r\\n, \\r), so a
    program of exactly the limit still assembles and runs, and one line more is refused."""
    from neurovm import limits
    from neurovm.rvm import run_rvm

    monkeypatch.setattr(limits, "MAX_PROGRAM_LINES", 6)
    for end in ("\n", "\r\n", "\r"):
        body = end.join([".register a p q nil", "main:", "    put a q", "", "    nop", "    halt"])
        assert run_rvm(assemble(body + end, "ok.nasm")).final["a"] == "q"  # 6 lines, ended
        assert run_rvm(assemble(body, "ok.nasm")).final["a"] == "q"        # 6, the last open
        with pytest.raises(NeurovmError, match=r"^big\.nasm: 7 lines, over the 6 a program may have$"):
            assemble(body + end + "    nop", "big.nasm")


def test_a_directive_that_names_what_comes_later_says_the_order_matters() -> None:
    """valid19 B1: `.mov a hv` above `.heap` said "unknown register 'hv'" of a register the
    file declares two lines down. The message says what to move; in order the program runs."""
    from neurovm.rvm import run_rvm

    body = "main:\n    put a x\n    mov hv a\n    mem\n    halt\n"
    with pytest.raises(NeurovmError, match=r"^o\.nasm:2:8: mov group: unknown register 'hv' "
                       r"\(\.heap declares it: put the \.heap line above this one\)$"):
        assemble(".register a x y nil\n.mov a hv\n.heap 4\n" + body, "o.nasm")
    with pytest.raises(NeurovmError, match=r"unknown register 'a' \(a directive names only "
                       r"registers the lines above it declare\)$"):
        assemble(".mov a b\n.register a x nil\n.register b x nil\nmain:\n    halt\n", "o.nasm")
    assert run_rvm(assemble(".register a x y nil\n.heap 4\n.mov a hv\n" + body, "o.nasm")).outcome == "halt"


def test_errors_take_the_file_name_of_assemble_file(tmp_path) -> None:
    path = tmp_path / "bad.nasm"
    path.write_text(HEAD + "    put a z\n")
    with pytest.raises(NeurovmError, match=re.escape(f"{path}:8:11: literal 'z'")):
        assemble_file(path)


def test_unreadable_file_is_a_user_error(tmp_path) -> None:
    with pytest.raises(NeurovmError, match="cannot read program"):
        assemble_file(tmp_path / "missing.nasm")


def test_memory_value_outside_the_destination() -> None:
    with pytest.raises(NeurovmError, match=r"^prog\.nasm:8:\d+: memory value 'q' is not a symbol"):
        assemble(HEAD + ".memory f x q\n", "prog.nasm")


def test_valid_head_assembles() -> None:
    assemble(HEAD + "    put a x | put r0 y\n    recall f | store p\n", "prog.nasm")


# ---------------------------------------------------------------------- addresses and pads

LAYOUT = """\
.register a x y nil
.register b x nil
.mov a b jmp
main:
    call f              ; 0 call, 1 pad
    halt                ; 2
f:  push a              ; 3
    pop a               ; 4, 5
    mov jmp a           ; 6
    rin                 ; 7 rin, 8 pad
    put a x | put b x   ; 9
    ret                 ; 10, 11, 12 pad
"""


def test_addresses_and_inserted_pads() -> None:
    p = assemble(LAYOUT, "layout.nasm")
    notes = [ins.note for ins in p.code]
    assert notes == [
        "call f",
        "pad",  # a call takes 2 addresses
        "halt",
        "push a",  # push 1
        "pop a 1/2",
        "pop a 2/2",  # pop 2
        "mov",
        "rin",
        "pad",  # rin 2
        "put",
        "ret 1/2",
        "ret 2/2",
        "pad",  # ret 3
        "halt (end)",  # appended after the last instruction
        "not_nil ret 1/2",
        "not_nil ret 2/2",
        "pad",  # rin's firmware (paper Fig. 7A, 1-7)
        "yes_nil pop",
        "yes_nil ret 1/2",
        "yes_nil ret 2/2",
        "pad",
    ]
    assert p.labels == {"main": 0, "f": 3, "__not_nil": 14, "__yes_nil": 17}
    assert p.entry == 0
    lines = [ins.loc.line if ins.loc else None for ins in p.code]
    assert lines[:13] == [5, 5, 6, 7, 8, 8, 9, 10, 10, 11, 12, 12, 12]
    gates = [ins.gate_names for ins in p.code]
    assert gates[0] == ("call", "push", "ret(store)")
    assert gates[1] == gates[8] == gates[12] == ("inc",)
    assert gates[3] == ("inc", "push", "stash_a(store)")
    assert gates[4] == ("inc", "pop") and gates[5] == ("inc", "stash_a")
    assert gates[7] == ("push", "ret(store)", "rin")
    assert gates[9] == ("inc", "put_a", "put_b")
    assert gates[10] == ("inc", "pop") and gates[11] == ("ret",)
    assert gates[17] == ("inc", "pop")  # yes_nil pops one frame more than not_nil


def test_targets_and_literals_are_keyed_one_address_later() -> None:
    """gts(t+1) = step(W_exe ipt(t)): the gates of address a act while ipt holds a + 1."""
    p = assemble(LAYOUT, "layout.nasm")
    assert p.memories["call"] == {"1": "3"}
    assert p.memories["put_a"] == {"10": "x"} and p.memories["put_b"] == {"10": "x"}
    assert p.memories["rin"] == {"nil": "17", "x": "14", "y": "14"}
    assert p.memories["inc"] == {str(a): str(a + 1) for a in range(len(p.code))}
    assert p.register("ipt").symbols == tuple(str(a) for a in range(len(p.code) + 1))


def test_entry_is_main_wherever_it_is() -> None:
    p = assemble(".register a x\nf: put a x\n   ret\nmain: call f\n", "m.nasm")
    assert p.entry == p.labels["main"] == 4  # f: 0 put, 1-3 ret
    q = assemble(".register a x\n   put a x\n", "m.nasm")
    assert q.entry == 0


def test_general_purpose_symbols_are_derived() -> None:
    p = assemble(LAYOUT.replace(".mov a b jmp", ".register r0\n.mov a b jmp r0"), "gp.nasm")
    assert set(p.register("r0").symbols) == {"x", "y", "nil"}
    assert set(p.register("jmp").symbols) == {"x", "y", "nil"}


def test_the_aligned_listing_lines_up_its_columns() -> None:
    """valid15 C2: `neurovm asm` padded the source column to 44 characters, so a longer line
    (a comment) pushed the note and gates out of line. The aligned listing sizes it to the
    widest line (cut at LISTING_SOURCE_MAX with "…"); the plain one, which machine
    fingerprints hash, is unchanged."""
    from neurovm.asm.program import LISTING_SOURCE_MAX

    text = (".register a p q nil\nmain:\n    put a p ; " + "c" * 40 + "\n"
            "    put a q ; " + "x" * 100 + "\n    halt\n")
    p = assemble(text, "m.nasm")
    rows = p.listing(aligned=True).splitlines()
    col = 23 + LISTING_SOURCE_MAX + 1  # address and label, the source column, a space
    for row, ins in zip(rows, p.code):
        assert row[col:].startswith(ins.note), (row, col)
    assert rows[1][23:col - 1].endswith("x…")
    plain = p.listing().splitlines()  # 44 columns, overrun as before
    assert plain[2][23 + 44 + 1:].startswith("halt") and "x" * 100 + " put" in plain[1]


def test_listing_shows_every_address() -> None:
    p = assemble(LAYOUT, "layout.nasm")
    lines = p.listing().splitlines()
    assert len(lines) == len(p.code)
    assert [int(ln.split()[0]) for ln in lines] == list(range(len(p.code)))
    # address, label, source line and text (comment included), note, open gates
    assert re.match(
        r"^\s*0\s+main:\s+5  call f .*; 0 call, 1 pad\s+call f\s+call push ret\(store\)$", lines[0]
    )
    assert re.match(r"^\s*1\s+5  call f .*\s+pad\s+inc$", lines[1])
    assert re.match(
        r"^\s*3\s+f:\s+7  f:  push a .*\s+push a\s+inc push stash_a\(store\)$", lines[3]
    )
    assert re.match(r"^\s*12\s+12  ret .*\s+pad\s+inc$", lines[12])
    assert re.match(r"^\s*13\s+halt \(end\)\s+halt$", lines[13])
    assert "__yes_nil:" in lines[17]


def test_connection_into_real_register_must_bind_every_key():
    from neurovm.asm import assemble
    from neurovm.errors import NeurovmError

    src = (".register k a b nil\n.real v 2\n.connection f k v\n.memory f a [1, 2]\n"
           "main:\n    put k a\n    recall f\n")
    with pytest.raises(NeurovmError, match=r"^real.nasm:3:13: connection 'f' into real-valued "
                       r"register 'v' must bind every symbol of 'k' \(it is recalled\); 'b' has "
                       r"no .memory$"):  # (valid14 B3: the line and column of the connection)
        assemble(src, "real.nasm")
    assemble(src.replace(".memory f a [1, 2]\n", ".memory f a [1, 2]\n.memory f b [0, 0]\n"
                        ".memory f nil [0, 0]\n"), "real.nasm")


# ---------------------------------------------------------------------- sizes a machine cannot hold


def test_many_symbols_assemble_in_linear_time() -> None:
    """100,000 symbols: every duplicate and membership check is a set lookup."""
    import time

    syms = " ".join(f"s{i}" for i in range(100_000))
    src = f".register many {syms}\n.register r0\n.mov many r0\n.connection f many r0 default s0\n" \
          ".memory f s99999 s1\nmain:\n    put many s5\n    mov r0 many\n"
    t0 = time.perf_counter()
    p = assemble(src, "many.nasm")
    assert time.perf_counter() - t0 < 20  # was a hang (quadratic); well under 2 s idle
    assert len(p.register("r0").symbols) == 100_000
    with pytest.raises(NeurovmError, match=r"^dup\.nasm:1:28: register 'many' lists symbol 's1' twice"):
        assemble(".register many s0 s1 s2 s3 s1\n", "dup.nasm")


@pytest.mark.parametrize(
    "src, where, what",
    [
        (".real big 1000000000\n", "big.nasm:1:11: ", "real-valued register 'big' of 1000000000 neurons"),
        (".stack 1000000000\n", "big.nasm:1:8: ", "a stack of depth 1000000000"),
    ],
)
def test_symbolic_sizes_over_the_build_limit_are_user_errors(src, where, what) -> None:
    with pytest.raises(NeurovmError) as info:
        assemble(src, "big.nasm")
    text = str(info.value)
    assert text.startswith(where + what) and "needs about" in text and "GiB" in text
    assert "NEUROVM_MAX_BUILD_BYTES" in text and "\n" not in text


def test_build_limit_from_environment_and_argument(monkeypatch) -> None:
    from neurovm.machine import DEFAULT_MAX_BUILD_BYTES, max_build_bytes

    monkeypatch.delenv("NEUROVM_MAX_BUILD_BYTES", raising=False)
    assert max_build_bytes() == DEFAULT_MAX_BUILD_BYTES == 4 * 2**30
    assert max_build_bytes(123) == 123
    monkeypatch.setenv("NEUROVM_MAX_BUILD_BYTES", "1e12")
    assert max_build_bytes() == 10**12
    assemble(".real big 1000000000\n", "big.nasm")  # 7.5 GiB is under 1 TB
    with pytest.raises(NeurovmError, match="over the build limit of 1.0 KiB"):
        assemble(".real big 1000\n", "big.nasm", max_build_bytes=1024)
    for bad in ("lots", "1_000", "\u0661\u0660\u0660", "nan", "-5"):  # ASCII decimals only
        monkeypatch.setenv("NEUROVM_MAX_BUILD_BYTES", bad)
        with pytest.raises(NeurovmError, match="is not a number of bytes"):
            max_build_bytes()


def test_listing_shows_every_label_of_an_address() -> None:
    p = assemble(".register a x\nmain:\nstart: put a x\n", "two.nasm")
    assert p.labels["main"] == p.labels["start"] == 0
    assert "main: start:" in p.listing().splitlines()[0]


def test_new_instructions_lay_out_as_documented() -> None:
    src = """\
.register a x y nil
.register lab
.heap 4
.program other f a=y
main:
    jmp f            ; 0 call, 1 pad
f:  put lab f        ; 2
    cmp a lab        ; 3-7
    jeq f            ; 8 __br8, 9 pad
    call lab         ; 10, 11
    alloc | in a     ; 12
"""
    p = assemble(src, "new.nasm")
    notes = [ins.note for ins in p.code[:13]]
    assert notes == ["jmp f", "pad", "put", *(f"cmp a lab {i}/5" for i in range(1, 6)),
                     "jeq f", "pad", "call lab", "pad", "alloc"]
    assert p.code[0].gate_names == ("call",)  # a jump without push or ret store
    assert p.memories["call"]["1"] == "2"
    assert p.code[8].gate_names == ("__br8",)
    assert p.memories["__br8"]["eq"] == "2" and p.memories["__br8"]["ne"] == "10"
    assert p.code[10].gate_names == ("jump_lab", "push", "ret(store)")
    assert p.memories["jump_lab"] == {"f": "2"}
    assert set(p.code[12].gate_names) == {"inc", "mov___hf_hp", "__hfx", "__in_a"}
    assert p.starts["other"].entry == 2 and p.starts["other"].presets == {"a": "y"}
    assert p.default_start == "main" and p.entry == 0
    assert set(p.register("jmp").symbols) >= {"eq", "ne", "nil"}
    assert p.register("hp").symbols == ("h0", "h1", "h2", "h3", "nil")
    assert set(p.register("hv").symbols) >= {"nil", "h0", "h3"}


def test_rvm_validates_memory_overrides() -> None:
    from neurovm.rvm import RVM

    p = assemble(HEAD + "    recall f\n", "prog.nasm")
    RVM(p, memories={"f": {"x": "x"}})
    for mem, msg in [({"g": {}}, "unknown connection 'g'"),
                     ({"f": {"q": "x"}}, "key 'q' of 'f' is not a symbol of 'a'"),
                     ({"f": {"x": "y"}}, "value 'y' of 'f' is not a symbol of 'b'")]:
        with pytest.raises(NeurovmError, match=re.escape(msg)):
            RVM(p, memories=mem)
    with pytest.raises(NeurovmError, match="no program named 'zz'"):
        RVM(p, start="zz")


@pytest.mark.parametrize("op", ["call", "jmp"])
def test_a_jump_through_a_register_without_labels_is_refused(op) -> None:
    """`call REG`/`jmp REG` through a register none of whose symbols is a label could only
    fault at run time; the assembler says so, at the site. One label among its symbols is
    enough (another symbol there is a run-time fault, as on the RVM)."""
    with pytest.raises(NeurovmError, match=re.escape(
            f"j.nasm:4:{6 + len(op)}: register 'r' holds no label (its symbols: a, b), "
            f"so '{op} r' could only fault")):
        assemble(f".register r a b\nmain:\n    put r a\n    {op} r\n    halt\n", "j.nasm")
    p = assemble(f".register r a f\nmain:\n    put r f\n    {op} r\n    halt\nf:\n    halt\n",
                 "j.nasm")
    from neurovm.rvm import RVM

    assert RVM(p).run().outcome == "halt"


JUMP_THROUGH = """
.register st s0 s1 done
.register n k0 k1 k2 k3
.connection up n n
.memory up k0 k1
.memory up k1 k2
.memory up k2 k3
main:
    put st s0
    jmp st
s0:
    recall up | put st s1
    jmp st
s1:
    recall up | put st done
    {op} st
done:
    halt
"""


@pytest.mark.parametrize("op", ["jmp", "call"])
def test_a_register_jumped_through_refuses_random_codes(op) -> None:
    """valid15 A2: `jmp st` / `call fn` with random codes on the label register recalled a
    noisy ipt, whose gates dropped `inc` a few ticks later (x8: 2 of 18 draws parted from the
    RVM, one with a wrong final register, exit 0, no warning). Refused at its .codec, as for
    ipt itself; with Hadamard codes both machines run the program alike."""
    from neurovm.nvm import NVM, compile_program
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    text = JUMP_THROUGH.format(op=op)
    for size in ("x8", "256"):
        with pytest.raises(NeurovmError, match=re.escape(
                "m.nasm:19:8: 'st' takes Hadamard codes only: 'jmp st' (line 10) recalls ipt")):
            assemble(text + f".codec st random {size}\n", "m.nasm")
    p = assemble(text + ".codec st 8\n", "m.nasm")
    ref = run_rvm(p)
    assert ref.outcome == "halt" and ref.final["n"] == "k2"
    assert first_divergence(ref.trace, NVM(compile_program(p)).run(1, record=True)
                            .result(0).trace) is None


@pytest.mark.parametrize("reg", ["ipt", "spt"])
def test_the_machines_own_registers_refuse_random_codes(reg) -> None:
    """Random codes on ipt or spt ran without a capacity warning and the NVM parted from the
    RVM on trivial programs (seven nops under `.codec ipt random 64`; 8 pushes under
    `.codec spt random x8`): refused at the directive. Hadamard sizes stay allowed."""
    for size in ("64", "x32"):
        with pytest.raises(NeurovmError, match=re.escape(
                f"m.nasm:1:12: {reg!r} takes Hadamard codes only")):
            assemble(f".codec {reg} random {size}\nmain:\n    halt\n", "m.nasm")
    p = assemble(f".codec {reg} 64\nmain:\n    halt\n", "m.nasm")
    assert p.register(reg).size == 64


@pytest.mark.parametrize("directive,needle", [
    (".stack +4", "2:8: expected an integer, got '+4'"),
    (".codec num +16", "2:12: expected an integer, got '+16'"),
    (".codec num random x+8", "2:19: expected a factor like x8, got 'x+8'"),
    (".heap 1_000", "2:7: expected an integer, got '1_000'"),
    (".stack -4", "2:8: stack depth must be >= 1, got -4"),
])
def test_directive_integers_are_ascii_digits(directive, needle) -> None:
    """fuzz15 F22: a leading + was taken (`.stack +4`, `x+8`) where the README says ASCII
    digits; a - stays readable so that its refusal can say why."""
    with pytest.raises(NeurovmError, match=re.escape(needle)):
        assemble(f".register num n0 n1 nil\n{directive}\nmain:\n    halt\n", "d.nasm")


def test_the_heaps_registers_declared_by_hand_are_named_as_the_heaps() -> None:
    """fuzz15 F23: `.register hv` and `.heap` said "register 'hv' declared twice", as if the
    program had declared it twice."""
    for text, needle in (
            (".register hv a b\n.heap 4\n",
             "2:1: .heap declares registers hp and hv, and 'hv' is declared already"),
            (".heap 2\n.real hv 3\n", "2:7: 'hv' is the heap's register"),  # check15 K1
            (".heap 4\n.register hp x\n", "2:11: 'hp' is the heap's register: .heap at line 1")):
        with pytest.raises(NeurovmError, match=re.escape(needle)):
            assemble(text + "main:\n    halt\n", "h.nasm")


def test_a_connection_into_a_real_register_takes_a_vector_default():
    """valid17 B1: the docs bind a real table's keys by `.memory` or `default`, but `default
    [1,2]` was read as a symbol and refused as "not a vector"; now the vector is recalled for
    every key no .memory binds (RVM and NVM alike), and a symbol there is still refused."""
    import torch

    from neurovm.nvm import NVM, compile_program
    from neurovm.rvm import run_rvm

    text = (".register k a b nil\n.real v 2\n.connection emb k v default {d}\n.memory emb b [3, 4]\n"
            "main:\n    put k a\n    recall emb\n    put k b\n    recall emb\n    put k a\n    recall emb\n    halt\n")
    for d in ("[1,2]", "[1, 2]", "[1 2]"):
        p = assemble(text.format(d=d), "r.nasm")
        assert p.memories["emb"] == {"a": (1.0, 2.0), "b": (3.0, 4.0), "nil": (1.0, 2.0)}
        ref = run_rvm(p)
        assert ref.final["v"] == (1.0, 2.0) and ref.outcome == "halt"
        run = NVM(compile_program(p), torch.float64).run(1, record=True).result(0)
        assert run.final["v"] == (1.0, 2.0) and run.ticks == ref.ticks
    with pytest.raises(NeurovmError, match="memory value of emb must be a vector of 2 numbers"):
        assemble(text.format(d="nil"), "r.nasm")


def test_an_odd_file_name_is_quoted_in_file_line_col_messages(tmp_path):
    """fuzz18 C2: a program whose name is not UTF-8 (or holds a space) was quoted in "cannot
    read" messages but printed raw (a lone surrogate) before :LINE:COL."""
    import os

    for name in (os.fsdecode(b"\xfd.nasm"), "my prog.nasm"):
        path = tmp_path / name
        path.write_text("main:\n    frob\n")
        with pytest.raises(NeurovmError) as e:
            assemble_file(path)
        shown = repr(str(path)) if " " in name else f"'{tmp_path}/\\xfd.nasm'"  # (the
        assert str(e.value) == f"{shown}:2:5: unknown instruction 'frob'"  # byte as \xfd)
    plain = tmp_path / "plain.nasm"
    plain.write_text("main:\n    frob\n")
    with pytest.raises(NeurovmError, match=re.escape(f"{plain}:2:5: unknown instruction")):
        assemble_file(plain)
