"""Every path the pipeline writes, relative to the project root; `dvc.yaml` names the same
paths (a test checks that they agree)."""

from pathlib import Path

DATA = Path("data")
RESULTS = Path("results")
REPORTS = Path("reports")
LOGS = Path("logs")  # timings and run summaries: git- and DVC-ignored, never a stage output
MODELS = Path("models")  # checkpoints a user supplies; the masks stage depends on the folder


def proposals_dir(dataset: str, backend: str) -> Path:
    """The masks stage's per-frame proposal cache of a dataset and backend."""
    return DATA / "proposals" / dataset / backend


def features_path(dataset: str, backend: str) -> Path:
    """The features stage's table of every proposal of a dataset and backend."""
    return DATA / "features" / dataset / f"{backend}.parquet"


WITHOUT_PREFILTER = "without_prefilter"  # the folder of the runs without the pre-filter
TUNED = "tuned"  # the tune stage's configuration (weights tuned on folds of scenes): results/<dataset>/<backend>/tuned/


def step_dir(dataset: str, backend: str, step: str) -> Path:
    """The tables of a step (`score`, `pick`, `trial`) of every weight configuration, one folder per
    configuration: a DVC output of the step's stage (the trial stage writes `pick` and `trial`)."""
    return RESULTS / dataset / backend / step


def step_metrics_path(dataset: str, backend: str, step: str, configuration: str) -> Path:
    """The metrics JSON of a step and configuration, in the step's metrics folder
    (`results/<dataset>/<backend>/metrics/<step>/`: JSON only, what `dvc metrics show` reads)."""
    return RESULTS / dataset / backend / "metrics" / step / f"{configuration}.json"


def results_dir(dataset: str, backend: str, configuration: str, without_prefilter: bool = False) -> Path:
    """The score stage's per-frame table, chosen masks and ranked candidates of one weight
    configuration; with `without_prefilter`, those of its run with every proposal a candidate."""
    folder = step_dir(dataset, backend, "score")
    return (folder / WITHOUT_PREFILTER if without_prefilter else folder) / configuration


def configurations_path(dataset: str, backend: str) -> Path:
    """The score stage's list of the weight configurations it scored, in table order, each with
    its weights (JSON): what the stages after it (the report, the cell shift) read them from."""
    return step_dir(dataset, backend, "score") / "configurations.json"


def chosen_masks_path(dataset: str, backend: str, configuration: str) -> Path:
    """The score stage's chosen masks of one configuration (frame ids, best and topmost mask ids):
    what the trial stage poses, in a folder of their own, so that a weight edit that keeps the
    choices leaves the trial stage's inputs as they were."""
    return step_dir(dataset, backend, "chosen") / f"{configuration}.csv"


def score_metrics_path(dataset: str, backend: str, configuration: str, without_prefilter: bool = False) -> Path:
    """The score stage's metrics JSON of one configuration (`results_dir`'s)."""
    step = f"score/{WITHOUT_PREFILTER}" if without_prefilter else "score"
    return step_metrics_path(dataset, backend, step, configuration)


def tune_paths(dataset: str, backend: str) -> dict[str, Path]:
    """The tune stage's outputs: `weights` (the tuned configuration, tuned on every frame, a
    conf/weights file), `folds` (each fold's weights, scenes and objectives, JSON),
    `per_frame` and `metrics` (the cross-validated choices, as the score stage writes them)."""
    folder = RESULTS / dataset / backend / TUNED
    return {
        "weights": folder / "weights.yaml",
        "folds": folder / "folds.json",
        "per_frame": folder / "per_frame.csv",
        "metrics": folder / "metrics.json",
    }


def pick_paths(dataset: str, backend: str, configuration: str) -> tuple[Path, Path]:
    """(per-frame pick poses CSV, summary JSON) of one weight configuration's chosen masks (the trial stage's)."""
    return (
        step_dir(dataset, backend, "pick") / configuration / "pick_poses.csv",
        step_metrics_path(dataset, backend, "pick", configuration),
    )


def trial_paths(dataset: str, backend: str, configuration: str | None) -> tuple[Path, Path]:
    """(per-pick trial CSV, summary JSON) of the trial stage of one weight configuration, or
    (`configuration` None) of the oracle's trials, which no proposer or weights decide."""
    if configuration is None:
        folder = RESULTS / dataset / "oracle"
        return folder / "trial.csv", folder / "trial_metrics.json"
    return (
        step_dir(dataset, backend, "trial") / configuration / "trial.csv",
        step_metrics_path(dataset, backend, "trial", configuration),
    )


def trial_figures_dir(dataset: str) -> Path:
    """The trial stage's figures, `<configuration>.png` each: its picks before and after the lift."""
    return reports_dir(dataset) / "trial_lifts"


BIN_CLEARING = "bin_clearing"  # the results folder of the bin-clearing episodes, which run on the generator's scenes


def episode_paths(backend: str, configuration: str) -> tuple[Path, Path, Path]:
    """(per-attempt CSV, per-episode CSV, summary JSON) of the bin-clearing episodes of one
    weight configuration; they run on the synthetic generator's scenes, whatever the dataset."""
    folder = RESULTS / BIN_CLEARING / backend / configuration
    metrics = RESULTS / BIN_CLEARING / "metrics" / backend / f"{configuration}.json"
    return folder / "attempts.csv", folder / "episodes.csv", metrics


def cell_shift_paths(backend: str) -> tuple[Path, Path]:
    """(per-frame CSV, summary JSON) of the cell-shift benchmark (binpick/shift/cells.py); it runs
    on the generator's settings, whatever the dataset."""
    return RESULTS / "cell_shift" / backend / "frames.csv", RESULTS / "cell_shift" / "metrics" / f"{backend}.json"


CODE = DATA / "code"  # the config stage's output: what code each stage script runs (binpick/core/code.py)


def reports_dir(dataset: str) -> Path:
    """The preview, proposal-quality and report stages' folder of a dataset."""
    return REPORTS / dataset


TABLES = "tables"  # the report stage's tables (CSV, Markdown, LaTeX): reports/<dataset>/tables/, beside its page


def proposal_quality_paths(dataset: str, backend: str) -> tuple[Path, Path]:
    """(summary JSON, per-instance CSV) of the proposal-quality stage."""
    folder = reports_dir(dataset)
    return folder / f"proposal_quality_{backend}.json", folder / f"proposal_quality_{backend}_instances.csv"


def log_path(stage: str, dataset: str, backend: str) -> Path:
    """A stage's timing and run summary (JSON), outside every DVC output."""
    return LOGS / stage / dataset / f"{backend}.json"


def set_aside_proposals_dir(proposals: Path) -> Path:
    """Where the masks stage keeps the cache files it takes out of a proposal cache folder
    (`proposals_dir`), never deleting one: those of frames no longer in the dataset, made
    from other frame content or another proposer, or corrupt. A sibling of the folder,
    `data/proposals/<dataset>/<backend>.set_aside`: outside the DVC output, ignored by
    git and DVC (`.gitignore`, `.dvcignore`)."""
    return proposals.parent / f"{proposals.name}.set_aside"
