"""Stage `config`: keep params.yaml, the configuration every other stage reads, composed from conf/.

DVC's Hydra integration composes params.yaml on `dvc exp run`; this stage does it on
`dvc repro` whenever `conf/` or the schema changed: every value that an edit of `conf/`
changed is carried into params.yaml, values set by `dvc exp run -S` are kept
(`binpick.core.compose.refresh_params`). DVC then reruns exactly the stages whose params
changed.

    python stages/config.py
"""

from binpick.core.compose import ParamsRecomposed, configure_logging, refresh_params
from binpick.core.config import ConfigValueError


def main() -> None:
    configure_logging()
    try:
        refresh_params()
    except (ConfigValueError, ParamsRecomposed) as exc:
        raise SystemExit(f"config stage: {exc}") from None


if __name__ == "__main__":
    main()
