"""Stage `config`: keep params.yaml, the configuration every other stage reads, composed from
conf/, and write what code each stage script runs.

DVC's Hydra integration composes params.yaml on `dvc exp run`; this stage does it on
`dvc repro` whenever `conf/` or the code changed: every value that an edit of `conf/`
changed is carried into params.yaml, values set by `dvc exp run -S` are kept
(`binpick.core.compose.refresh_params`). DVC then reruns exactly the stages whose params
changed.

It also writes `data/code/<script>.json` for every other script of stages/: the modules of
the script's import closure with their SHA-256 (`binpick.core.code.code_identity`). Each
stage depends on its script's file, so an edit of a module reruns exactly the stages that
import it, directly or through another, an edit of a module no stage imports (the capture
program, the command line) reruns none, and every stage comes after this one in the DAG:
it reads params.yaml as this stage left it.

    python stages/config.py
"""

import json
import logging
from pathlib import Path

from binpick.core.code import code_identity
from binpick.core.compose import ParamsRecomposed, configure_logging, refresh_params
from binpick.core.config import ConfigValueError
from binpick.core.files import write_atomically
from binpick.core.paths import CODE

logger = logging.getLogger(__name__)


def write_code_identities() -> None:
    CODE.mkdir(parents=True, exist_ok=True)
    scripts = sorted(p for p in Path("stages").glob("*.py") if p.stem != "config")
    for script in scripts:
        identity = code_identity(script.as_posix())
        write_atomically(CODE / f"{script.stem}.json", (json.dumps(identity, indent=1) + "\n").encode())
    logger.info("the code of %d stage scripts -> %s", len(scripts), CODE)


def main() -> None:
    configure_logging()
    write_code_identities()
    try:
        refresh_params()
    except (ConfigValueError, ParamsRecomposed) as exc:
        raise SystemExit(f"config stage: {exc}") from None


if __name__ == "__main__":
    main()
