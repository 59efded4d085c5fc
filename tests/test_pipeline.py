"""`dvc repro` tells the truth, on a fresh clone of the project:

- a fresh clone's `dvc repro` writes the committed dvc.lock byte for byte and leaves git clean
  (`full_pipeline_copy`, the nightly tier; the rest on the small default data, `pipeline_copy`);
- each stage's code dependencies are the package folders it imports;
- editing any library module or config file makes exactly the stages that read it stale;
- a weight edit reruns only its score stage and the report;
- the commands run with the project's interpreter without an activated environment;
- a checkpoint is a dependency of the masks stage and reaches it through `dvc exp run -S`;
- a sweep's point runs as a DVC experiment and shows in `dvc exp show` and `dvc metrics diff`.
"""

import json
import subprocess
import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest
import yaml

from tests.conftest import PROJECT, THESIS_CONFIGURATIONS, dvc, run

RESTORED = ("params.yaml", "dvc.lock", "data/conf_composed.yaml")  # what the config stage rewrites


def stage_names(copy: Path) -> list[str]:
    """Every stage of the pipeline, foreach stages expanded (`dvc stage list`)."""
    listing = dvc("stage", "list", "--names-only", cwd=copy)
    assert listing.returncode == 0, listing.stderr
    return listing.stdout.split()


def stale(copy: Path) -> set[str]:
    status = dvc("status", "--json", cwd=copy)
    assert status.returncode == 0, status.stderr
    return set(json.loads(status.stdout or "{}"))


@contextmanager
def edited(copy: Path, relative: str, text: str) -> Iterator[Path]:
    """`relative` holds `text` inside the block; it and what the config stage rewrites are restored after."""
    keep = {name: (copy / name).read_bytes() for name in (relative, *RESTORED)}
    (copy / relative).write_text(text)
    try:
        yield copy / relative
    finally:
        for name, data in keep.items():
            (copy / name).write_bytes(data)


def ran_stages(output: str) -> set[str]:
    return {line.split("'")[1] for line in output.splitlines() if line.startswith("Running stage '")}


def imported_packages(stage_script: Path) -> set[str]:
    """The binpick subpackages that importing a stage script loads."""
    code = (
        "import importlib.util, sys; spec = importlib.util.spec_from_file_location('stage', sys.argv[1]); "
        "spec.loader.exec_module(importlib.util.module_from_spec(spec)); "
        "print(' '.join(sorted({m.split('.')[1] for m in sys.modules if m.startswith('binpick.')})))"
    )
    result = subprocess.run([sys.executable, "-c", code, str(stage_script)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return set(result.stdout.split())


STAGE_SCRIPTS = {
    "config": "config",
    "synth": "synth",
    "preview": "preview",
    "masks": "masks",
    "proposal_quality": "proposal_quality",
    "features": "features",
    "score": "score",
    "score_without_prefilter": "score",
    "pick": "pick",
    "trial": "trial",
    "trial_oracle": "trial",
    "episodes": "episodes",
    "tune": "tune",
    "report": "report",
}


def script_of(stage: str) -> str:
    return STAGE_SCRIPTS[stage.split("@")[0]]


@pytest.fixture(scope="module")
def packages_read() -> dict[str, set[str]]:
    """Stage script -> the binpick subpackages it imports."""
    return {name: imported_packages(PROJECT / "stages" / f"{name}.py") for name in set(STAGE_SCRIPTS.values())}


def test_a_fresh_clone_reproduces_the_committed_lock_and_leaves_git_clean(full_pipeline_copy: Path) -> None:
    copy = full_pipeline_copy
    assert (copy / "dvc.lock").read_bytes() == (copy.parent / "committed_dvc.lock").read_bytes()
    assert stale(copy) == set()
    git = subprocess.run(["git", "status", "--porcelain"], cwd=copy, capture_output=True, text=True)
    assert git.stdout == ""


def test_dvc_yaml_outputs_are_the_paths_the_library_writes() -> None:
    """Output paths are defined once in binpick/core/paths.py; dvc.yaml names the same ones."""
    from dvc.repo import Repo

    from binpick.core.compose import load_params
    from binpick.core.paths import (
        episode_paths,
        features_path,
        pick_paths,
        proposal_quality_paths,
        proposals_dir,
        reports_dir,
        results_dir,
        trial_figure_path,
        trial_paths,
    )

    config = load_params(PROJECT / "params.yaml")
    name, backend = config.dataset.name, config.proposals.backend
    with Repo(str(PROJECT)) as repo:
        outs = {
            str(out.fs_path.relative_to(PROJECT))
            if hasattr(out.fs_path, "relative_to")
            else str(Path(out.fs_path).relative_to(PROJECT))
            for stage in repo.index.stages
            for out in stage.outs
        }
    library = {
        proposals_dir(name, backend),
        features_path(name, backend),
        *proposal_quality_paths(name, backend),
        reports_dir(name) / "dataset_summary.json",
        reports_dir(name) / "README.md",
    }
    library |= {
        results_dir(name, backend, c) / f
        for c in config.configurations
        for f in ("metrics.json", "per_frame.csv", "chosen_masks.csv", "ranked_candidates.csv")
    }
    library |= {
        results_dir(name, backend, c, without_prefilter=True) / f
        for c in config.without_prefilter
        for f in ("metrics.json", "per_frame.csv", "chosen_masks.csv", "ranked_candidates.csv")
    }
    library |= {
        path for c in config.configurations for path in (*pick_paths(name, backend, c), *trial_paths(name, backend, c))
    }
    library |= set(trial_paths(name, backend, None))
    library |= {trial_figure_path(name, c) for c in config.configurations}
    library |= {path for c in config.episodes.configurations for path in episode_paths(backend, c)}
    assert {str(p) for p in library} <= outs


def test_the_stages_that_pose_track_every_pick_setting_the_pose_reads() -> None:
    import inspect
    import re

    from binpick.picking import pose

    read = {f"pick.{key}" for key in re.findall(r"\bcfg\.(\w+)", inspect.getsource(pose))}
    assert "pick.surface_tolerance_mm" in read
    stages = yaml.safe_load((PROJECT / "dvc.yaml").read_text())["stages"]
    for name in ("pick", "trial_oracle", "episodes"):
        params = set(stages[name].get("do", stages[name])["params"])
        assert "pick" in params or read <= params, (name, read - params)


@pytest.mark.stage
def test_stage_code_dependencies_are_the_package_folders_it_imports(packages_read: dict[str, set[str]]) -> None:
    stages = yaml.safe_load((PROJECT / "dvc.yaml").read_text())["stages"]
    for name, stage in stages.items():
        deps = stage.get("do", stage)["deps"]
        folders = {d.split("/")[1] for d in deps if d.startswith("binpick/")}
        assert folders == packages_read[script_of(name)], name
        assert f"stages/{script_of(name)}.py" in deps, name
    assert "pybullet" not in " ".join(stages["masks"]["deps"])
    assert {name for name, packages in packages_read.items() if "synth" in packages} == {
        "synth",
        "trial",
        "episodes",
    }  # pybullet


def test_editing_a_library_module_makes_exactly_its_importers_stale(
    pipeline_copy: Path, packages_read: dict[str, set[str]]
) -> None:
    """One module of each package folder (the last by name): a stage's code dependencies are whole
    folders (test_stage_code_dependencies_are_the_package_folders_it_imports checks which), so
    any other module of a folder makes the same stages stale; and the command-line entry point
    binpick/__main__.py, which no stage reads."""
    stages = stage_names(pipeline_copy)
    root = pipeline_copy / "binpick"
    folders = sorted(p for p in root.iterdir() if (p / "__init__.py").is_file())
    assert {p.name for p in folders} == set().union(*packages_read.values())  # every folder some stage reads
    modules = [max(p for p in folder.glob("*.py") if p.name != "__init__.py") for folder in folders]
    for module in [*modules, root / "__main__.py"]:
        relative = str(module.relative_to(pipeline_copy))
        package = module.relative_to(root).parts[0]
        expected = {s for s in stages if package in packages_read[script_of(s)]}
        with edited(pipeline_copy, relative, module.read_text() + "\n# edited\n"):
            assert stale(pipeline_copy) == expected, relative


CONFIGURATIONS = (*THESIS_CONFIGURATIONS, "final_occlusion_separation")  # `configurations` of conf/config.yaml
ALL_SCORES = {f"score@{c}" for c in CONFIGURATIONS}
UNFILTERED_SCORES = {"score_without_prefilter@final"}  # `without_prefilter` of conf/config.yaml
ALL_PICKS = {score.replace("score@", "pick@") for score in ALL_SCORES}
ALL_TRIALS = {score.replace("score@", "trial@") for score in ALL_SCORES} | {"trial_oracle"}
EPISODE_CONFIGURATIONS = ("final", "depth_only")  # `episodes.configurations` of conf/episodes/default.yaml
ALL_EPISODES = {f"episodes@{c}" for c in EPISODE_CONFIGURATIONS}
TUNE = {"tune"}  # reads the features and the candidates' settings, not the weight configurations
FRAME_READERS = (
    {"preview", "masks", "proposal_quality", "features", "report"}
    | ALL_SCORES
    | UNFILTERED_SCORES
    | ALL_PICKS
    | ALL_TRIALS
    | TUNE
)
CONF_EDITS = {  # conf file -> (text replaced, replacement, stages that read the changed value)
    "conf/config.yaml": ("n_frames: 4", "n_frames: 3", {"preview"}),
    "conf/score.yaml": ("outputs/score", "outputs/scores", set()),  # manual score runs only
    "conf/dataset/synthetic_bricks.yaml": ("format: sileane", "format: capture", FRAME_READERS),
    "conf/dataset/sileane.yaml": ("format: sileane", "format: capture", set()),
    "conf/dataset/capture.yaml": ("format: capture", "format: sileane", set()),
    "conf/dataset/bop.yaml": ("format: bop", "format: sileane", set()),
    "conf/synth/default.yaml": ("seed: 0", "seed: 1", {"synth"} | ALL_TRIALS | ALL_EPISODES),  # their bin
    "conf/proposals/geometric.yaml": (
        "nms_iou: 0.9",
        "nms_iou: 0.8",
        {"masks", "proposal_quality", "features", "report"}
        | ALL_SCORES
        | UNFILTERED_SCORES
        | ALL_PICKS
        | ALL_EPISODES
        | TUNE,
    ),
    "conf/proposals/sam.yaml": ("points_per_side: 32", "points_per_side: 16", set()),
    "conf/proposals/sam_prompted.yaml": ("max_prompts: 256", "max_prompts: 128", set()),
    # the runs without the pre-filter do not read its thresholds
    "conf/filter/sam_confidence.yaml": (
        "predicted_iou_above: 0.8",
        "predicted_iou_above: 0.7",
        ALL_SCORES | ALL_EPISODES | TUNE | {"report"},
    ),  # Table 5 names it
    "conf/filter/none.yaml": ("stability_score_above: null", "stability_score_above: 0.5", set()),
    "conf/area/range.yaml": ("mode: range", "mode: upper_limit", ALL_SCORES | UNFILTERED_SCORES | ALL_EPISODES | TUNE),
    "conf/area/upper_limit.yaml": ("mode: upper_limit", "mode: range", set()),
    "conf/area/gt_relative.yaml": ("mode: gt_relative", "mode: range", set()),
    "conf/report/default.yaml": ("overlay_frames: 6", "overlay_frames: 4", {"report"}),
    "conf/pick/default.yaml": (
        "disc_radius_mm: 10.0",
        "disc_radius_mm: 9.0",
        ALL_PICKS | {"trial_oracle"} | ALL_EPISODES,
    ),
    "conf/trial/default.yaml": ("lift_height_mm: 100.0", "lift_height_mm: 90.0", ALL_TRIALS | ALL_EPISODES),
    "conf/episodes/default.yaml": ("attempts_per_object: 2.0", "attempts_per_object: 3.0", ALL_EPISODES | {"report"}),
    "conf/tune/default.yaml": ("trials_per_fold: 200", "trials_per_fold: 100", TUNE),
    # The executor changes no result: no stage tracks it, switching the default's kind included.
    "conf/executor/serial.yaml": ("kind: serial", "kind: processes\nworkers: 2", set()),
    "conf/executor/processes.yaml": ("workers: null", "workers: 2", set()),
    "conf/executor/ray.yaml": ("max_retries: 3", "max_retries: 1", set()),
    **{
        f"conf/weights/{c}.yaml": (
            "depth: 30",
            "depth: 31",
            {f"score@{c}", "report"}
            | ({f"score_without_prefilter@{c}"} & UNFILTERED_SCORES)
            | ({f"episodes@{c}"} & ALL_EPISODES),
        )
        for c in CONFIGURATIONS
    },
}


def test_every_config_file_has_an_edit_case() -> None:
    assert set(CONF_EDITS) == {str(p.relative_to(PROJECT)) for p in (PROJECT / "conf").rglob("*.yaml")}


# The edits that some stage reads, one file per config group; of the weight configurations, those
# that reaches the runs without the pre-filter and the episodes, and one that reaches neither.
SAMPLED_WEIGHTS = {f"conf/weights/{c}.yaml" for c in ("final", "depth_var")}
READ_EDITS = sorted(f for f, (_, _, readers) in CONF_EDITS.items() if readers and not f.startswith("conf/weights/"))
UNREAD_EDITS = sorted(f for f, (_, _, readers) in CONF_EDITS.items() if not readers)


@pytest.mark.parametrize("relative", [*READ_EDITS, *sorted(SAMPLED_WEIGHTS)])
def test_editing_a_config_file_makes_exactly_its_readers_stale(pipeline_copy: Path, relative: str) -> None:
    old, new, readers = CONF_EDITS[relative]
    text = (pipeline_copy / relative).read_text()
    assert old in text
    with edited(pipeline_copy, relative, text.replace(old, new)):
        # the config stage's own work, by hand (DVC running it: the test below and every rerun test)
        result = run([str(pipeline_copy / "stages" / "py"), "stages/config.py"], pipeline_copy)
        assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
        assert stale(pipeline_copy) == readers | {"config"}  # config: DVC has not recorded that run


def test_editing_the_config_files_no_stage_reads_makes_nothing_stale(pipeline_copy: Path) -> None:
    """Every file of UNREAD_EDITS edited at once: the options not chosen, the manual runs' own
    settings, the executors; if none of them together makes a stage stale, none does alone."""
    assert len(UNREAD_EDITS) >= 10
    with ExitStack() as stack:
        for relative in UNREAD_EDITS:
            old, new, _ = CONF_EDITS[relative]
            text = (pipeline_copy / relative).read_text()
            assert old in text, relative
            stack.enter_context(edited(pipeline_copy, relative, text.replace(old, new)))
        assert stale(pipeline_copy) == {"config"}  # before it runs, only the composition knows
        result = dvc("repro", "--single-item", "config", cwd=pipeline_copy)
        assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
        assert stale(pipeline_copy) == set()


@contextmanager
def rerun(copy: Path, relative: str, text: str) -> Iterator[Path]:
    """`edited`, for a test that reruns the pipeline with the edit: after the block, even when an
    assertion in it failed, the committed outputs come back from DVC's cache (`dvc checkout`,
    not a recomputation), so that the copy is as `dvc repro` left it for the tests after it."""
    try:
        with edited(copy, relative, text) as path:
            yield path
    finally:
        checkout = dvc("checkout", "--force", cwd=copy)
        assert checkout.returncode == 0, checkout.stdout[-2000:] + checkout.stderr[-2000:]


def test_a_weight_edit_reruns_only_its_score_stage_and_the_report(pipeline_copy: Path) -> None:
    relative = "conf/weights/depth_var.yaml"
    text = (pipeline_copy / relative).read_text()
    outputs = sorted(p for p in (pipeline_copy / "results").rglob("*") if p.is_file())
    keep = {p: p.read_bytes() for p in outputs}
    with rerun(pipeline_copy, relative, text.replace("border: 0", "border: 3")):
        repro = dvc("repro", cwd=pipeline_copy)
        assert repro.returncode == 0, repro.stdout[-2000:] + repro.stderr[-2000:]
        changed = {p.relative_to(pipeline_copy).parts[3:] for p, data in keep.items() if p.read_bytes() != data}
        assert {parts[0] for parts in changed} == {"depth_var"}
        # its pick and trial stages rerun only when the chosen masks (and so the poses) changed
        downstream = {
            stage
            for stage, output in (("pick@depth_var", "chosen_masks.csv"), ("trial@depth_var", "pick_poses.csv"))
            if ("depth_var", output) in changed
        }
        assert ran_stages(repro.stdout) == {"config", "score@depth_var", "report"} | downstream
    assert stale(pipeline_copy) == set()


@pytest.mark.stage
def test_dvc_commands_run_without_an_activated_environment(tmp_path: Path) -> None:
    """stages/py runs the project's .venv; without one (and no binpick on PATH) it says what to do in one line."""
    (tmp_path / "stages").mkdir()
    launcher = tmp_path / "stages" / "py"
    launcher.write_bytes((PROJECT / "stages" / "py").read_bytes())
    launcher.chmod(0o755)
    result = run([str(launcher), "-c", "print(1)"], tmp_path, venv_on_path=False)
    assert result.returncode == 1 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and "make test" in result.stderr
    (tmp_path / ".venv").symlink_to(Path(sys.executable).parents[1])
    result = run([str(launcher), "-c", "import binpick, hydra; print('ok')"], tmp_path, venv_on_path=False)
    assert result.returncode == 0 and result.stdout == "ok\n"


def test_a_checkpoint_is_a_tracked_dependency_that_reaches_the_stages_that_propose(pipeline_copy: Path) -> None:
    checkpoint = pipeline_copy / "models" / "sam_vit_b_01ec64.pth"
    checkpoint.write_bytes(b"not a checkpoint")
    try:
        assert stale(pipeline_copy) == {"masks"} | ALL_EPISODES  # the episodes propose live
        result = dvc(
            "exp",
            "run",
            "--temp",
            "-S",
            "proposals=sam",
            "-S",
            "proposals.checkpoint=models/sam_vit_b_01ec64.pth",
            cwd=pipeline_copy,
        )
        assert result.returncode != 0
        assert "Running stage 'masks'" in result.stdout
        assert "sam_vit_b_01ec64.pth" in result.stdout + result.stderr
        assert "https://github.com/facebookresearch/segment-anything#model-checkpoints" in result.stdout + result.stderr
    finally:
        checkpoint.unlink()
    assert stale(pipeline_copy) == set()


def test_an_experiment_runs_as_a_dvc_experiment_shown_with_its_metrics(pipeline_copy: Path) -> None:
    """A point of a sweep: depth_var's area weight (a configuration no episode or unfiltered run
    reads) by `dvc exp run --temp -S`: it reruns that score stage and the report, and its pick
    and trial when the chosen masks changed, and shows in `dvc exp show` and `dvc metrics diff`."""
    result = dvc("exp", "run", "--temp", "-n", "area-5", "-S", "configurations.depth_var.area=5", cwd=pipeline_copy)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert ran_stages(result.stdout) - {"pick@depth_var", "trial@depth_var"} == {"score@depth_var", "report"}
    shown = dvc("exp", "show", "--json", cwd=pipeline_copy)
    assert shown.returncode == 0, shown.stderr
    experiments = {e["name"]: e for row in json.loads(shown.stdout) for e in row.get("experiments") or []}
    assert "area-5" in experiments
    diff = dvc("metrics", "diff", "HEAD", "area-5", "--json", cwd=pipeline_copy)
    assert diff.returncode == 0, diff.stderr
    changed = json.loads(diff.stdout)
    depth_var = changed["results/synthetic_bricks/geometric/depth_var/metrics.json"]
    assert "best.f1" in depth_var and depth_var["best.f1"]["old"] != depth_var["best.f1"]["new"]
    assert not any("weights" in key or "filter" in key for key in depth_var)  # metrics files hold metrics only
    assert not any("/final/" in path for path in changed)  # another configuration's metrics did not move
    assert stale(pipeline_copy) == set()  # --temp: the workspace is untouched


def test_a_prefilter_edit_reruns_the_filtered_score_stages_and_the_report_only(pipeline_copy: Path) -> None:
    """Table 5 (both settings) changes, and Table 11 where the chosen masks changed (on the small
    data they may not); Table 3 (no pre-filter) keeps its inputs."""
    relative = "conf/filter/sam_confidence.yaml"
    reports = pipeline_copy / "reports" / "synthetic_bricks"
    before = {name: (reports / name).read_bytes() for name in ("table3.csv", "table5.csv", "table11.csv")}
    text = (pipeline_copy / relative).read_text()
    with rerun(pipeline_copy, relative, text.replace("stability_score_above: 0.9", "stability_score_above: 0.8")):
        repro = dvc("repro", cwd=pipeline_copy)
        assert repro.returncode == 0, repro.stdout[-2000:] + repro.stderr[-2000:]
        assert (
            ran_stages(repro.stdout) - ALL_TRIALS - ALL_PICKS == {"config", "report"} | ALL_SCORES | ALL_EPISODES | TUNE
        )
        changed = {name for name, data in before.items() if (reports / name).read_bytes() != data}
        assert "table5.csv" in changed and "table3.csv" not in changed
        assert "stability_score > 0.8" in (reports / "table5.md").read_text()
    assert stale(pipeline_copy) == set()
