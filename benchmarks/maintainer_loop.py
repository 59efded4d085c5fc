"""The maintainer loop on a fresh clone of this checkout's HEAD: what each install costs and
how long the test tiers take. Targets: `make repro`'s environment under 1.5 GB with no torch,
CUDA library or Ray; `make check` under 2 minutes; `make test` under 12 minutes.

In a temporary folder: `git clone` of HEAD; the default install (`make .venv/.installed-default`,
what `make repro` installs before it runs the pipeline) timed, sized, and searched for torch,
CUDA libraries and Ray; the same lock installed into a second new environment, whose
`pip freeze` must equal the first's; then every extra (`make .venv/.installed-all`, what
`make test` and `make check` install) timed and sized. With `--tiers`, `make check` and
`make test` timed in the clone, and `git status` after each. Run from the project root:

    python benchmarks/maintainer_loop.py [--tiers]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from arguments import PROJECT  # benchmarks/arguments.py, beside this script

TARGET_VENV_GB = 1.5
TARGET_CHECK_S = 120.0
TARGET_TEST_S = 720.0
HEAVY = ("torch", "torchvision", "triton", "ray", "nvidia-")  # what the default install must not hold


def timed(command: list[str], cwd: Path) -> tuple[float, str]:
    """Seconds `command` took in `cwd`, and its output; it must succeed (its output's tail is printed if not)."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    start = time.perf_counter()
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if result.returncode != 0:
        sys.exit(f"{' '.join(command)} failed in {cwd}:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return seconds, result.stdout


def size_gb(folder: Path) -> float:
    return int(subprocess.run(["du", "-sb", str(folder)], capture_output=True, text=True).stdout.split()[0]) / 1e9


def freeze(venv: Path) -> list[str]:
    listing = subprocess.run(
        [str(venv / "bin" / "pip"), "freeze", "--exclude-editable"], capture_output=True, text=True
    )
    return listing.stdout.splitlines()


def heavy_packages(frozen: list[str]) -> list[str]:
    return [line for line in frozen if line.lower().startswith(HEAVY)]


def verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tiers", action="store_true", help="also time make check and make test in the clone")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        clone = Path(folder) / "binpick"
        subprocess.run(["git", "clone", "-q", str(PROJECT), str(clone)], check=True)
        print(f"fresh clone of {PROJECT} at HEAD, {os.cpu_count()} CPUs")
        seconds, _ = timed(["make", ".venv/.installed-default"], clone)
        default = freeze(clone / ".venv")
        gb = size_gb(clone / ".venv")
        print(
            f"  default install (make repro's): {seconds:.0f} s, {gb:.2f} GB, {len(default)} packages "
            f"(target < {TARGET_VENV_GB} GB: {verdict(gb < TARGET_VENV_GB)}); "
            f"torch, CUDA or Ray: {heavy_packages(default) or 'none'}"
        )
        second = Path(folder) / "second"
        subprocess.run([sys.executable, "-m", "venv", str(second)], check=True)
        pip = str(second / "bin" / "pip")
        subprocess.run(
            [pip, "install", "--quiet", "-r", str(clone / "requirements" / "default.txt")],
            check=True,
            capture_output=True,
        )
        same = freeze(second) == default
        print(f"  the default lock installed again in a new environment: pip freeze {'equal' if same else 'DIFFERS'}")
        seconds, _ = timed(["make", ".venv/.installed-all"], clone)
        everything = freeze(clone / ".venv")
        print(
            f"  every extra on top (make test's): {seconds:.0f} s, {size_gb(clone / '.venv'):.2f} GB, "
            f"{len(everything)} packages"
        )
        if args.tiers:
            for target, goal in (("check", TARGET_CHECK_S), ("test", TARGET_TEST_S)):
                seconds, output = timed(["make", target], clone)
                status = subprocess.run(["git", "status", "--porcelain"], cwd=clone, capture_output=True, text=True)
                print(
                    f"  make {target}: {seconds:.0f} s (target < {goal:.0f} s: {verdict(seconds < goal)}); "
                    f"git status after it: {'clean' if not status.stdout else status.stdout.strip()}"
                )
                for line in output.splitlines():  # each tier's pytest summary
                    if line.startswith("=") and " in " in line and ("passed" in line or "failed" in line):
                        print(f"    {line.strip('= ')}")


if __name__ == "__main__":
    main()
