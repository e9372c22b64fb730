"""``python -m neurovm ...`` is ``neurovm ...`` (cli33 X16: "'neurovm' is a package and
cannot be directly executed"; ``python -m neurovm.cli`` is the same command line)."""

from neurovm.cli import main

main()
