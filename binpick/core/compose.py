"""Composing `conf/` into the pipeline's configuration, and reading it back checked.

`conf/config.yaml` composes the whole pipeline. DVC's Hydra integration (`hydra.enabled`
in `.dvc/config`) writes that composition to `params.yaml` on every `dvc exp run`, with
the `-S` overrides applied; the `config` stage writes it on `dvc repro` when `conf/`
changed (`refresh_params`). Every DVC stage reads `params.yaml` (`load_params`), so what
a stage ran with is exactly what DVC tracks as its params. Run by hand with Hydra
overrides, a stage composes `conf/` itself (`stage_config`).

Paths are relative to the project root, the working directory of every stage.
"""

import hashlib
import logging
import os
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from binpick.core.code import code_and_libraries_sha256, installed_versions
from binpick.core.config import EXECUTOR_SCHEMAS, PROPOSAL_SCHEMAS, Config, ConfigValueError
from binpick.core.errors import DatasetError
from binpick.core.memo import Memo
from binpick.core.paths import MODELS

logger = logging.getLogger(__name__)

CONF_DIR = Path("conf")
PARAMS_FILE = Path("params.yaml")
COMPOSE_CODE = "binpick/core/compose.py"  # its import closure (the schema, OmegaConf) checks and composes configs
ENV_INTERPOLATION = re.compile(rb"\$\{oc\.env:([A-Za-z_][A-Za-z0-9_]*)")  # a value conf/ takes from the environment


@contextmanager
def hydra_set_aside() -> Iterator[None]:
    """Hydra's global state uninitialised inside the block and as it was after: Hydra's
    `initialize_*` refuse an initialised one, and a library may hold it (importing `sam2`
    initialises it with the sam2 package's model configs)."""
    from hydra.core.global_hydra import GlobalHydra

    held = GlobalHydra.instance().hydra
    GlobalHydra.instance().clear()
    try:
        yield
    finally:
        GlobalHydra.instance().clear()
        if held is not None:
            GlobalHydra.instance().initialize(held)


def compose_conf(overrides: Sequence[str] = (), config_name: str = "config", conf_dir: Path = CONF_DIR) -> DictConfig:
    """`conf_dir/<config_name>.yaml` composed with Hydra `overrides` and resolved, as DVC composes it."""
    from hydra import compose, initialize_config_dir  # only stages that compose pay for importing Hydra

    with hydra_set_aside(), initialize_config_dir(str(Path(conf_dir).resolve()), version_base=None):
        cfg = compose(config_name=config_name, overrides=list(overrides))
    OmegaConf.resolve(cfg)
    return cfg


def conf_identity(conf_dir: Path) -> dict:
    """What decides the composition of `conf_dir` besides the code: the SHA-256 of the bytes of
    every file under it, by its path there (`files`), and the environment variables the files
    read (`${oc.env:NAME}`) with their values (`environment`)."""
    contents = {
        p.relative_to(conf_dir).as_posix(): p.read_bytes() for p in sorted(Path(conf_dir).rglob("*")) if p.is_file()
    }
    names = {m.decode() for data in contents.values() for m in ENV_INTERPOLATION.findall(data)}
    return {
        "files": {name: hashlib.sha256(data).hexdigest() for name, data in contents.items()},
        "environment": {name: os.environ.get(name) for name in sorted(names)},
    }


def composed_container(conf_dir: Path = CONF_DIR) -> dict:
    """`compose_conf()` of `conf_dir` as plain dicts and lists, from the store of results computed
    once (`binpick.core.memo`) when the files of `conf_dir`, the environment variables they read
    (`conf_identity`), the composing code and Hydra's version are as before: Hydra's import and
    composition take 0.4 s of a config stage."""
    key = {
        "conf": conf_identity(conf_dir),
        "code": code_and_libraries_sha256(COMPOSE_CODE),
        "hydra": installed_versions(("hydra",)),
    }
    return Memo().get("conf_composition", key, lambda: OmegaConf.to_container(compose_conf(conf_dir=conf_dir)))


def params_text(cfg: DictConfig) -> str:
    """The text of `params.yaml` for a composed config, byte for byte as DVC writes it."""
    return OmegaConf.to_yaml(cfg)


def union_member(node: DictConfig | dict | None, schemas: dict[str, type], group: str, key: str) -> Any:
    """The `group` node checked against the one of `schemas` that its `key` names (`proposals`
    by its `backend`, `executor` by its `kind`): OmegaConf has no union of structured configs."""
    name = None if node is None else node.get(key)
    if name not in schemas:
        raise ConfigValueError(f"config value {group}.{key}: must be one of {list(schemas)}, got {name!r}")
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schemas[name]), node))


def to_config(cfg: DictConfig | dict) -> Config:
    """A composed config checked against the schema (`binpick.core.config`): types, keys and ranges."""
    cfg = OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg
    proposals = union_member(cfg.proposals, PROPOSAL_SCHEMAS, "proposals", "backend")
    executor = union_member(cfg.get("executor"), EXECUTOR_SCHEMAS, "executor", "kind")
    config: Config = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), cfg))
    config.proposals, config.executor = proposals, executor
    return config


def checked_config(cfg: dict | Path) -> Config:
    """`to_config` of a composed config (plain dicts and lists, or a YAML file of it), from the
    store of results computed once (`binpick.core.memo`) when the same config was checked by the
    same code (the schema's checks take 0.1-0.2 s a stage); a config that fails them is not kept."""
    code = code_and_libraries_sha256(COMPOSE_CODE)
    if isinstance(cfg, Path):
        key = {"yaml_sha256": hashlib.sha256(cfg.read_bytes()).hexdigest(), "code": code}
        return Memo().get("checked_config", key, lambda: to_config(OmegaConf.load(cfg)))
    return Memo().get("checked_config", {"config": cfg, "code": code}, lambda: to_config(cfg))


def load_params(path: Path = PARAMS_FILE) -> Config:
    """The pipeline's configuration as DVC tracks it: `params.yaml`, checked (`checked_config`)."""
    if not Path(path).is_file():
        raise FileNotFoundError(
            f"{path}: no pipeline configuration; run `dvc repro` or `dvc exp run` from the "
            f"project root (they compose it from conf/)"
        )
    config = checked_config(Path(path))
    checkpoint = getattr(config.proposals, "checkpoint", None)
    if checkpoint is not None and MODELS.absolute() not in Path(checkpoint).absolute().parents:
        raise ConfigValueError(
            f"config value proposals.checkpoint: {checkpoint} lies outside {MODELS}/, the folder "
            f"DVC tracks for the masks stage: copy or link the file into {MODELS}/ "
            f"(models/README.md)"
        )
    return config


def stage_config(overrides: Sequence[str], conf_dir: Path = CONF_DIR) -> Config:
    """A stage script's configuration: `params.yaml` when run without arguments (as DVC runs
    it), else `conf_dir/config.yaml` composed with the given Hydra overrides (a run by hand)."""
    return to_config(compose_conf(overrides, conf_dir=conf_dir)) if overrides else load_params()


def configure_logging() -> None:
    """Stage logs to stdout, one line per record with time, logger and level."""
    logging.basicConfig(
        level=logging.INFO, stream=sys.stdout, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s"
    )


@contextmanager
def bad_input_in_one_line(program: str, keep_going: bool = False) -> Iterator[None]:
    """Bad input (a DatasetError, whose message names the file, or a ConfigValueError, which names
    the key) ends the program with that one line on stderr, "PROGRAM: error: ...", and exit
    status 2, not a traceback. A file the system would not let it read or write (an OSError
    naming the file: a full disk, a read-only folder, a name too long) ends it in one line too,
    "PROGRAM: error: FILE: PROBLEM", with exit status 1 (the input was not wrong); any other
    error is a bug and keeps its traceback. With `keep_going` (a job of a Hydra sweep) bad
    input prints its line and is raised again, so that the sweep's launcher records the job
    as failed and runs the others, and Hydra ends the sweep with the first failure and exit
    status 1, as for any failed job."""
    try:
        yield
    except (DatasetError, ConfigValueError) as error:
        print(f"{program}: error: {error}", file=sys.stderr)
        if keep_going:
            raise
        raise SystemExit(2) from None
    except OSError as error:
        if error.filename is None or error.strerror is None:
            raise
        print(f"{program}: error: {error.filename}: {error.strerror}", file=sys.stderr)
        raise SystemExit(1) from None


def run_stage(main: Callable[[Config], None], script: str) -> None:
    """Run a stage script's `main` on its configuration (`stage_config` of its command-line
    arguments, `conf/` beside the script's `stages/` folder), logging to stdout; bad input in
    one line (`bad_input_in_one_line`)."""
    configure_logging()
    with bad_input_in_one_line(Path(script).stem):
        main(stage_config(sys.argv[1:], Path(script).resolve().parents[1] / CONF_DIR))


CONF_COMPOSED = Path("data") / "conf_composed.yaml"  # what conf/ composed to at the last refresh (config stage output)
INTERPOLATED_KEYS = (
    "dataset.name",
    "dataset.root",
    "dataset.models",
    "proposals.backend",
    "synth.out_dir",
)  # what dvc.yaml interpolates into its paths and stage names
MISSING_VALUE = object()  # a key absent from one side of `merge_conf_edit`


class ParamsRecomposed(RuntimeError):
    """params.yaml changed a value that dvc.yaml interpolates; the running `dvc repro` is stale."""


def merge_conf_edit(before: Any, after: Any, params: Any) -> Any:
    """Three-way merge: `params` with the changes that an edit of conf/ made (`before` -> `after`).

    Where `params` still holds `before`'s value, it takes `after`'s (keys added or removed
    by the edit too); where it differs, it was set on purpose (`dvc exp run -S`) and is kept.
    Nested mappings are merged key by key, in `after`'s key order.
    """
    if params == before:
        return after
    if not (isinstance(before, dict) and isinstance(after, dict) and isinstance(params, dict)):
        return params
    merged = {}
    for key in [*after, *(k for k in params if k not in after)]:
        if key not in after and params.get(key) == before.get(key):
            continue  # removed by the edit and not set on purpose
        merged[key] = merge_conf_edit(
            before.get(key, MISSING_VALUE), after.get(key, MISSING_VALUE), params.get(key, MISSING_VALUE)
        )
    return {k: v for k, v in merged.items() if v is not MISSING_VALUE}


def changed_keys(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two nested mappings."""
    if isinstance(old, dict) and isinstance(new, dict):
        return [
            k
            for key in sorted(set(old) | set(new), key=str)
            for k in changed_keys(old.get(key, MISSING_VALUE), new.get(key, MISSING_VALUE), f"{prefix}{key}.")
        ]
    return [] if old == new else [prefix.rstrip(".")]


def refresh_params(params_path: Path = PARAMS_FILE, composed_path: Path = CONF_COMPOSED) -> list[str]:
    """Carry an edit of conf/ into params.yaml; check the result; return the keys that changed.

    `composed_path` holds what conf/ composed to the last time; without it (a fresh clone)
    conf/ is taken as unchanged since params.yaml was composed, and params.yaml as it is.
    Raises `ConfigValueError` when the result is not a valid
    configuration, and `ParamsRecomposed` when a key that dvc.yaml interpolates changed
    (DVC resolved dvc.yaml before this stage ran: `dvc repro` has to start again).
    """
    after = composed_container()
    params = OmegaConf.to_container(OmegaConf.load(params_path)) if Path(params_path).is_file() else after
    before = OmegaConf.to_container(OmegaConf.load(composed_path)) if Path(composed_path).is_file() else after
    merged = merge_conf_edit(before, after, params)
    checked_config(merged)
    changed = changed_keys(params, merged)
    text = params_text(OmegaConf.create(merged))
    if not Path(params_path).is_file() or Path(params_path).read_text() != text:
        Path(params_path).write_text(text)
    Path(composed_path).parent.mkdir(parents=True, exist_ok=True)
    Path(composed_path).write_text(params_text(OmegaConf.create(after)))
    logger.info("params.yaml %s", f"updated from conf/: {', '.join(changed)}" if changed else "is current with conf/")
    stale = [k for k in INTERPOLATED_KEYS if k in changed]
    if stale:
        raise ParamsRecomposed(
            f"params.yaml: {', '.join(stale)} changed, and dvc.yaml's stage names and paths "
            f"use them: run `dvc repro` again"
        )
    return changed
