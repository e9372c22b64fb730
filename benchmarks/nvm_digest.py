"""A digest of everything the restacking NVM computes, for the source tree on PYTHONPATH.

A change to the NVM tick that claims to keep the numbers (a faster op, a buffer reused, a
transposed copy kept in step) must leave this digest unchanged. Run it under the new tree
and under an older checkout (``git worktree add``) and compare the two lines::

    PYTHONPATH=src python benchmarks/nvm_digest.py
    PYTHONPATH=/tmp/old/src python benchmarks/nvm_digest.py

It hashes, for 40 random problems each of 3, 5 and 7 blocks (7 bases, float32, no autograd),
run as one batch of 40 and the first 6 also alone: every instance's tick count, every joint
command (tick and value, bit for bit) and the final activity of every register.
"""

import hashlib
import json
import sys

if sys.argv[1:]:  # (bench35: `--help` ran the whole digest, and so did any other argument)
    if sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        raise SystemExit(0)
    print(f"nvm_digest.py: error: takes no arguments, got {sys.argv[1]!r}", file=sys.stderr)
    raise SystemExit(2)

import torch

from neurovm import bench
from neurovm.blocks.encode import problem_weights
from neurovm.blocks.machine import problem_memories
from neurovm.blocks.vocabulary import DEFAULT_BASES, MAX_HEIGHT
from neurovm.episode import restack_nvm

torch.set_num_threads(1)
nvm = restack_nvm(DEFAULT_BASES, MAX_HEIGHT, "none")
digest = hashlib.sha256()
instances = 0
for blocks in (3, 5, 7):
    problems = bench._problems(40, blocks=blocks, seed=blocks)
    for group in [[p] for p in problems[:6]] + [problems]:
        weights = problem_weights(nvm.compiled, [problem_memories(p) for p in group])
        with torch.no_grad():
            run = nvm.run(len(group), weights=weights, outputs=("jnt",))
        for b in range(len(group)):
            digest.update(str(run.ticks[b]).encode())
            for t, v in run.outputs["jnt"][b]:
                digest.update(str(t).encode())
                digest.update(v.numpy().tobytes())
        for v in run.acts.values():
            digest.update(v.numpy().tobytes())
        instances += len(group)
json.dump({"instances": instances, "torch": torch.__version__, "digest": digest.hexdigest()},
          sys.stdout)
print()
