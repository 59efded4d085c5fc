"""Print the installed distributions that requirements/all.txt does not pin: what a virtual
environment made from an older lock still holds. The Makefile uninstalls them, so that an
environment installed from the lock holds the locked set and nothing else.

    .venv/bin/python requirements/unlisted.py
"""

import re
from importlib.metadata import distributions
from pathlib import Path

LOCK = Path(__file__).with_name("all.txt")  # every extra's lock: default.txt pins a subset of it
PROJECT_NAME = "binpick"  # installed from the checkout, not from the lock


def canonical(name: str) -> str:
    """A distribution name as PEP 503 normalises it (`Flufl.Lock` -> `flufl-lock`)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def main() -> None:
    pinned = {
        canonical(line.split("==")[0])
        for line in LOCK.read_text().splitlines()
        if "==" in line and not line.startswith((" ", "#"))
    }
    installed = {canonical(d.metadata["Name"]) for d in distributions()}
    print(" ".join(sorted(installed - pinned - {PROJECT_NAME})))


if __name__ == "__main__":
    main()
