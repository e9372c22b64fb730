"""Shared test setup: make ``tests/`` importable so tests can ``from strategies import ...``."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))


@pytest.fixture(scope="module")
def one_torch_thread():
    """Run a module's tests on one torch thread (restored after).

    The NVM's tensors are tiny; on a busy machine torch's thread pool spends far longer
    waiting for its threads than computing (one batched property test took 50 s instead of
    2 s). ``NVM.run`` now limits itself; compiling weights and decoding do not.
    """
    import torch  # here, not at the top: tests that never touch torch don't import it

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


#: a two-block swap on three bases: the smallest problem the CLI's commands solve
TWO_BLOCK_SWAP = {"bases": 3, "start": [["b0", "b1"], [], []], "goal": [["b1", "b0"], [], []]}


@pytest.fixture
def problem_file(tmp_path: Path) -> Path:
    """:data:`TWO_BLOCK_SWAP` as a problem file (a module may define its own instead)."""
    import json

    f = tmp_path / "p.json"
    f.write_text(json.dumps(TWO_BLOCK_SWAP))
    return f
