"""`python -m binpick <command>`: `pick` (binpick/picking/cli.py), the pick of one frame, and
`serve` (binpick/service/cli.py), the pick service over HTTP."""

import sys

COMMANDS = ("pick", "serve")

USAGE = f"usage: python -m binpick {{{','.join(COMMANDS)}}} ... (python -m binpick pick --help)"

if __name__ == "__main__":
    if sys.argv[1:2] in (["-h"], ["--help"]):
        print(USAGE)
        sys.exit(0)
    if sys.argv[1:2] == ["pick"]:
        from binpick.picking.cli import main
    elif sys.argv[1:2] == ["serve"]:
        try:
            from binpick.service.cli import main
        except ModuleNotFoundError as error:
            print(f"serve: error: {error.name} is not installed: pip install -e '.[serve]'", file=sys.stderr)
            sys.exit(2)
    else:
        print(USAGE, file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[2:]))
