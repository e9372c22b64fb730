"""``python -m neurovm.cli ...`` is ``neurovm ...``."""

from neurovm.cli import main

main()
