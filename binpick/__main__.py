"""`python -m binpick <command>`; the one command is `pick` (binpick/picking/cli.py)."""

import sys

COMMANDS = ("pick",)

USAGE = f"usage: python -m binpick {{{','.join(COMMANDS)}}} ... (python -m binpick pick --help)"

if __name__ == "__main__":
    if sys.argv[1:2] in (["-h"], ["--help"]):
        print(USAGE)
        sys.exit(0)
    if sys.argv[1:2] != ["pick"]:
        print(USAGE, file=sys.stderr)
        sys.exit(2)
    from binpick.picking.cli import main

    sys.exit(main(sys.argv[2:]))
