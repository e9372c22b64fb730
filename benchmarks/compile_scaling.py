"""Compile seconds and memory against program length (issue 12), as JSON on stdout.

Each length runs in a fresh process, so ``max_rss_bytes`` is that build's own peak.
Usage: python benchmarks/compile_scaling.py [LENGTH ...]   (default 500 1000 2000 10000)
The 10,000-address build needs about 7.8 GB, so the build limit is raised for it here.
"""

from __future__ import annotations

import json
import subprocess
import sys

CHILD = (
    "import json, sys; from neurovm.nvm.compile_bench import compile_figure; "
    "print(json.dumps(compile_figure(int(sys.argv[1]), max_build_bytes=int(sys.argv[2]))))"
)


def main(lengths: list[int]) -> None:
    figures = []
    for n in lengths:
        out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(16 * 2**30)],
                             check=False, capture_output=True, text=True)
        if out.returncode != 0:
            figures.append({"addresses": n, "error": out.stderr.strip().splitlines()[-1:]})
        else:
            figures.append(json.loads(out.stdout))
        print(json.dumps(figures[-1]), file=sys.stderr)
    print(json.dumps({"compile": figures}, indent=1))


if __name__ == "__main__":
    from neurovm.experiments.bench_cli import count, guard

    guard(lambda: main([count(a, "LENGTH") for a in sys.argv[1:]] or [500, 1000, 2000, 10000]),
          help_text=__doc__)
