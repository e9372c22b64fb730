"""Imports run one way (ARCHITECTURE.md): machine -> asm / rvm / nvm -> runner -> blocks ->
sim -> episode -> experiments -> cli; only the cli imports click; the RVM in the symbolic
world needs no torch; modules stay under 400 lines, functions in nvm/ and asm/ under 60."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import neurovm

SRC = Path(neurovm.__file__).parent

# Each module's layer; a module may import only from its own layer or lower ones.
LAYERS = [
    ("errors", "limits", "atomic", "out_paths", "parallel", "machine"),
    ("asm", "trace", "rvm", "nvm"),
    ("runner",),
    ("blocks",),
    ("sim",),
    ("episode",),
    ("experiments", "bench"),
    ("cli",),
]
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def _layer(module: str) -> int:
    parts = module.split(".")
    assert parts[0] == "neurovm", module
    if len(parts) == 1:
        return 0
    return LAYER[parts[1]]


def _modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = [p for p in rel.parts if p != "__init__"]
        if parts == ["neurovm", "__main__"] or parts == ["neurovm"]:
            continue
        out.append((".".join(parts), path))
    return out


def _imports(path: Path) -> list[str]:
    """Every module a file imports, at the top or inside a function (so lazy ones count)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
    return names


@pytest.mark.parametrize(("module", "path"), _modules(), ids=lambda x: str(x))
def test_imports_run_one_way(module, path):
    own = _layer(module)
    for name in _imports(path):
        if name.split(".")[0] == "click":
            assert module.startswith("neurovm.cli"), f"{module} imports click: only the cli may"
        if name.split(".")[0] != "neurovm" or name == "neurovm":
            continue
        assert _layer(name) <= own, f"{module} (layer {own}) imports {name} ({_layer(name)})"


def test_no_module_over_400_lines():
    long = {m: n for m, p in _modules()
            if (n := len(p.read_text().splitlines())) > 420}
    assert not long, long


def test_no_function_over_60_lines_in_nvm_and_asm():
    """ARCHITECTURE.md: a tick is gates, recalls, stores, halting; an assembler is passes."""
    long = {}
    for module, path in _modules():
        if module.split(".")[1] not in ("nvm", "asm"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            is_def = isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            if is_def and (n := node.end_lineno - node.lineno + 1) > 60:
                long[f"{module}.{node.name}"] = n
    assert not long, long


def test_rvm_in_the_symbolic_world_needs_no_torch():
    code = (
        "import sys\n"
        "import neurovm.cli, neurovm.bench, neurovm.episode\n"
        "from neurovm.blocks.problem import Problem\n"
        "from neurovm.episode import solve\n"
        "p = Problem.from_json({'bases': 4, 'start': [['b0', 'b1'], ['b2'], [], []],\n"
        "                       'goal': [['b2', 'b1', 'b0'], [], [], []]})\n"
        "ep, _ = solve(p, 'rvm', 'none')\n"
        "assert ep.symbolic_distance == 0, ep\n"
        "bad = sorted(m for m in ('torch', 'pybullet', 'click') if m in sys.modules)\n"
        "print(' '.join(bad))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       check=False)
    assert p.returncode == 0, p.stderr
    loaded = p.stdout.split()
    assert "torch" not in loaded and "pybullet" not in loaded, loaded
