"""Allow ``python -m auvtune``; also the console entry point.

The command line's libraries take a while to load: a Ctrl-C meanwhile ends with one line,
not a traceback.
"""

import sys


def main() -> None:
    """Load the command line and run it."""
    try:
        from auvtune.cli.main import main as cli_main
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
    cli_main()


if __name__ == "__main__":
    main()
