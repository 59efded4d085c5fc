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


WITHOUT_PREFILTER = "without_prefilter"  # the results folder of the runs without the pre-filter


def results_dir(dataset: str, backend: str, configuration: str, without_prefilter: bool = False) -> Path:
    """The score stage's metrics, per-frame table and ranked candidates of one weight configuration;
    with `without_prefilter`, those of its run with every proposal a candidate."""
    folder = RESULTS / dataset / backend
    return (folder / WITHOUT_PREFILTER if without_prefilter else folder) / configuration


TUNED = "tuned"  # the tune stage's configuration (weights tuned on folds of scenes): results/<dataset>/<backend>/tuned/


def tune_paths(dataset: str, backend: str) -> dict[str, Path]:
    """The tune stage's outputs: `weights` (the tuned configuration, tuned on every frame, a
    conf/weights file), `folds` (each fold's weights, scenes and objectives, JSON),
    `per_frame` and `metrics` (the cross-validated choices, as the score stage writes them)."""
    folder = results_dir(dataset, backend, TUNED)
    return {
        "weights": folder / "weights.yaml",
        "folds": folder / "folds.json",
        "per_frame": folder / "per_frame.csv",
        "metrics": folder / "metrics.json",
    }


def pick_paths(dataset: str, backend: str, configuration: str) -> tuple[Path, Path]:
    """(per-frame pick poses CSV, summary JSON) of the pick stage of one weight configuration."""
    folder = results_dir(dataset, backend, configuration)
    return folder / "pick_poses.csv", folder / "pick_metrics.json"


def trial_paths(dataset: str, backend: str, configuration: str | None) -> tuple[Path, Path]:
    """(per-pick trial CSV, summary JSON) of the trial stage of one weight configuration, or
    (`configuration` None) of the oracle's trials, which no proposer or weights decide."""
    folder = RESULTS / dataset / "oracle" if configuration is None else results_dir(dataset, backend, configuration)
    return folder / "trial.csv", folder / "trial_metrics.json"


BIN_CLEARING = "bin_clearing"  # the results folder of the bin-clearing episodes, which run on the generator's scenes


def episode_paths(backend: str, configuration: str) -> tuple[Path, Path, Path]:
    """(per-attempt CSV, per-episode CSV, summary JSON) of the bin-clearing episodes of one
    weight configuration; they run on the synthetic generator's scenes, whatever the dataset."""
    folder = RESULTS / BIN_CLEARING / backend / configuration
    return folder / "attempts.csv", folder / "episodes.csv", folder / "episode_metrics.json"


def reports_dir(dataset: str) -> Path:
    """The preview, proposal-quality and report stages' folder of a dataset."""
    return REPORTS / dataset


def trial_figure_path(dataset: str, configuration: str) -> Path:
    """The trial stage's figure of a configuration's picks before and after the lift."""
    return reports_dir(dataset) / f"trial_lifts_{configuration}.png"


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
