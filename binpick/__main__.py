"""`python -m binpick <command>`; the one command is `pick` (binpick/picking/cli.py)."""

import sys

COMMANDS = ("pick",)

if __name__ == "__main__":
    if sys.argv[1:2] != ["pick"]:
        sys.exit(f"usage: python -m binpick {{{','.join(COMMANDS)}}} ... (python -m binpick pick --help)")
    from binpick.picking.cli import main

    sys.exit(main(sys.argv[2:]))
