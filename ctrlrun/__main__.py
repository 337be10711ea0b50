"""``python -m ctrlrun``: the ``ctrlrun`` command (the console script's entry point)."""

from ctrlrun.cli import main

main()
