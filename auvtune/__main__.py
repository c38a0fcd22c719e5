"""Allow ``python -m auvtune``."""

from auvtune.cli import main

main()
