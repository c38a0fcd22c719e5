"""Allow ``python -m auvtune``; also the console entry point.

The command line's libraries take a while to load: a Ctrl-C meanwhile ends with one line,
not a traceback.
"""

import gc
import sys

# A full garbage collection scans every object, and with numpy, scipy, numba, pandas and
# matplotlib loaded that is a few hundred thousand objects, 0.05-0.1 s of CPU each. With the
# interpreter's default (one after every 10 collections of the middle generation, once the
# old objects grew by a quarter) a default run makes five, which find next to nothing: the
# old objects are modules, classes and compiled kernels that live as long as the process.
# Short-lived garbage (a generation's candidates, a figure) is still collected by the two
# young generations.
FULL_COLLECTION_EVERY = 100  # collections of the middle generation (interpreter: 10)


def main() -> None:
    """Load the command line and run it."""
    young, middle, _ = gc.get_threshold()
    gc.set_threshold(young, middle, FULL_COLLECTION_EVERY)
    try:
        from auvtune.cli.main import main as cli_main
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
    try:
        cli_main()
    finally:
        # At exit the interpreter collects again while it tears the modules down, each pass
        # scanning every object (about 0.9 s of CPU after a default run, more than drawing a
        # figure) to free memory the operating system reclaims anyway: frozen objects are
        # skipped. atexit handlers and reference-counted finalizers still run; cyclic garbage
        # alive at the freeze is left to the operating system (results are written by then).
        gc.freeze()


if __name__ == "__main__":
    main()
