"""`dvc repro` tells the truth, on a fresh clone of the project:

- a fresh clone's `dvc repro` writes the committed dvc.lock byte for byte and leaves git clean
  (`full_pipeline_copy`, the nightly tier; the rest on the small default data, `pipeline_copy`);
- each stage's code dependency is its script's code identity, the script's import closure;
- editing any library module or config file makes exactly the stages that read it stale;
- a weight edit reruns the config stage, the score stage (which also runs the episodes and the
  cell shift) and the report, the trial stage (the poses and trials) only when the chosen masks changed;
- the commands run with the project's interpreter without an activated environment;
- a checkpoint is a dependency of the masks stage and reaches it through `dvc exp run -S`;
- a sweep's point runs as a DVC experiment and shows in `dvc exp show` and `dvc metrics diff`.
"""

import json
import platform
import re
import subprocess
import sys
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest
import yaml

from binpick.core.code import code_identity, module_closure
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
    """`relative` holds `text` inside the block; it, what the config stage rewrites and the code
    identities it writes are restored after."""
    keep = {name: (copy / name).read_bytes() for name in (relative, *RESTORED)}
    keep |= {p.relative_to(copy).as_posix(): p.read_bytes() for p in (copy / "data" / "code").glob("*.json")}
    (copy / relative).write_text(text)
    try:
        yield copy / relative
    finally:
        for name, data in keep.items():
            (copy / name).write_bytes(data)


def ran_stages(output: str) -> set[str]:
    return {line.split("'")[1] for line in output.splitlines() if line.startswith("Running stage '")}


def run_config_stage(copy: Path) -> None:
    """The config stage's own work, by hand (DVC running it: the tests that rerun the pipeline)."""
    result = run([str(copy / "stages" / "py"), "stages/config.py"], copy)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]


def dvc_stages() -> dict[str, dict]:
    """dvc.yaml's stages, each as its `do` for a foreach stage."""
    return {
        name: stage.get("do", stage)
        for name, stage in yaml.safe_load((PROJECT / "dvc.yaml").read_text())["stages"].items()
    }


def script_of(stage: dict) -> str:
    """The stage script a dvc.yaml stage runs (`stages/<name>.py`)."""
    return re.search(r"stages/(\w+)\.py", stage["cmd"]).group(0)


def test_each_stage_depends_on_the_code_its_script_runs() -> None:
    """The config stage names its own modules (it writes the others' code identities); every
    other stage depends on its script's code identity and on no source file or folder."""
    for name, stage in dvc_stages().items():
        sources = [d for d in stage["deps"] if d.startswith(("binpick", "stages"))]
        if name == "config":
            assert {"binpick", "stages", "conf"} <= set(stage["deps"]), stage["deps"]
            continue
        script = script_of(stage)
        assert sources == [] and f"data/code/{Path(script).stem}.json" in stage["deps"], name


def imported_modules(script: str) -> set[str]:
    """The binpick modules that importing a stage script loads (its module-level imports), as paths."""
    code = (
        "import importlib.util, sys; spec = importlib.util.spec_from_file_location('stage', sys.argv[1]); "
        "spec.loader.exec_module(importlib.util.module_from_spec(spec)); "
        "print(' '.join(sorted(m.__file__ for n, m in sys.modules.items() if n.startswith('binpick') and m.__file__)))"
    )
    result = subprocess.run([sys.executable, "-c", code, str(PROJECT / script)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return {Path(f).resolve().relative_to(PROJECT).as_posix() for f in result.stdout.split()}


@pytest.mark.stage
def test_a_code_identity_is_the_import_closure_and_holds_what_the_script_loads() -> None:
    """What a stage script loads when imported lies in its code identity (the closure adds the
    imports inside functions); the identity hashes each module's bytes; pybullet's packages
    are in no closure of a stage that does not simulate."""
    scripts = {script_of(stage) for stage in dvc_stages().values()} - {"stages/config.py"}
    for script in sorted(scripts):
        identity = code_identity(script)
        assert list(identity["modules"]) == list(module_closure(script)) and script in identity["modules"]
        loaded = imported_modules(script)
        assert loaded - {m for m in loaded if m.endswith("__init__.py")} <= set(identity["modules"]), script
    simulating = {s for s in scripts if "binpick/synth/generator.py" in module_closure(s)}
    assert simulating == {
        "stages/synth.py",
        "stages/trial.py",
        "stages/score.py",  # the episodes and the cell shift
    }  # pybullet
    assert not any("hardware" in m for s in scripts for m in module_closure(s))  # the capture program


def test_the_config_stage_names_its_own_modules() -> None:
    config = dvc_stages()["config"]
    assert {d for d in config["deps"] if d.endswith(".py")} <= set(module_closure("stages/config.py"))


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
        CODE,
        TABLES,
        chosen_masks_path,
        episode_paths,
        features_path,
        pick_paths,
        proposal_quality_paths,
        proposals_dir,
        reports_dir,
        results_dir,
        score_metrics_path,
        trial_figures_dir,
        trial_paths,
        tune_paths,
    )

    config = load_params(PROJECT / "params.yaml")
    name, backend = config.dataset.name, config.proposals.backend
    with Repo(str(PROJECT)) as repo:
        outs = [Path(str(out.fs_path)).relative_to(PROJECT) for stage in repo.index.stages for out in stage.outs]

    def written(path: Path) -> bool:
        return any(path == out or out in path.parents for out in outs)

    library = {
        CODE / "score.json",
        proposals_dir(name, backend),
        features_path(name, backend),
        *proposal_quality_paths(name, backend),
        reports_dir(name) / "dataset_summary.json",
        reports_dir(name) / "README.md",
        reports_dir(name) / TABLES / "table11.csv",
        *tune_paths(name, backend).values(),
        *trial_paths(name, backend, None),
    }
    for c in config.configurations:
        library |= {results_dir(name, backend, c) / "per_frame.csv", score_metrics_path(name, backend, c)}
        library |= {chosen_masks_path(name, backend, c), *pick_paths(name, backend, c), *trial_paths(name, backend, c)}
        library.add(trial_figures_dir(name) / f"{c}.png")
    for c in config.without_prefilter:
        library |= {results_dir(name, backend, c, True) / "per_frame.csv", score_metrics_path(name, backend, c, True)}
    library |= {path for c in config.episodes.configurations for path in episode_paths(backend, c)}
    assert [str(p) for p in sorted(library) if not written(p)] == []


def test_the_stages_that_pose_track_every_pick_setting_the_pose_reads() -> None:
    import inspect

    from binpick.picking import pose

    read = {f"pick.{key}" for key in re.findall(r"\bcfg\.(\w+)", inspect.getsource(pose))}
    assert "pick.surface_tolerance_mm" in read
    stages = dvc_stages()
    for name in ("trial", "trial_oracle", "score"):  # score: its episodes and cell shift pose
        params = set(stages[name]["params"])
        assert "pick" in params or read <= params, (name, read - params)


def script_stages(copy: Path) -> dict[str, str]:
    """Stage name (foreach stages expanded) -> the script it runs."""
    by_name = dvc_stages()
    return {name: script_of(by_name[name.split("@")[0]]) for name in stage_names(copy)}


@pytest.mark.parametrize(
    "relative",
    [
        "binpick/core/rle.py",
        "binpick/data/textfiles.py",
        "binpick/picking/answer.py",
        "binpick/proposals/sam.py",
        "binpick/report/tables.py",  # the report's only
        "binpick/scoring/tuning.py",
        "binpick/synth/generator.py",
        "binpick/trial/suction.py",
        "binpick/hardware/realsense.py",  # the capture program: no stage
        "binpick/__main__.py",  # the command line: no stage
    ],
)
def test_editing_a_library_module_makes_exactly_its_importers_stale(pipeline_copy: Path, relative: str) -> None:
    """A module of each package folder: exactly the stages whose script imports it, directly or
    through another, once the config stage wrote the code identities (before, only it knows)."""
    module = pipeline_copy / relative
    expected = {s for s, script in script_stages(pipeline_copy).items() if relative in module_closure(script)}
    if relative == "binpick/report/tables.py":
        assert expected == {"report"}
    if relative.startswith("binpick/hardware") or relative == "binpick/__main__.py":
        assert expected == set()
    with edited(pipeline_copy, relative, module.read_text() + "\n# edited\n"):
        assert stale(pipeline_copy) == {"config"}
        run_config_stage(pipeline_copy)
        assert stale(pipeline_copy) == expected | {"config"}, relative


CONFIGURATIONS = (*THESIS_CONFIGURATIONS, "final_occlusion_separation", "final_metric_area")  # of conf/config.yaml
TRIALS = {"trial", "trial_oracle"}
TUNE = {"tune"}  # reads the features and the candidates' settings, not the weight configurations
SCORE = {"score"}  # scores every configuration, runs the episodes and the cell shift (live, on the generator's scenes)
FRAME_READERS = {"preview", "masks", "proposal_quality", "features", "score", "report"} | TRIALS | TUNE
# conf file -> (text replaced, replacement, stages that track the changed value). A stage that reads
# a value through an earlier stage's output tracks that output instead, and goes stale once that
# stage has run (dvc.yaml's header): the synth settings through the dataset folder's
# generator.json (the trials), the weight configurations through the score stage's
# configurations.json (the report), the proposer settings through the proposal cache and the
# features table.
CONF_EDITS = {
    "conf/config.yaml": ("n_frames: 4", "n_frames: 3", {"preview"}),
    "conf/score.yaml": ("outputs/score", "outputs/scores", set()),  # manual score runs only
    "conf/dataset/synthetic_bricks.yaml": ("format: sileane", "format: capture", FRAME_READERS),
    "conf/dataset/sileane.yaml": ("format: sileane", "format: capture", set()),
    "conf/dataset/capture.yaml": ("format: capture", "format: sileane", set()),
    "conf/dataset/bop.yaml": ("format: bop", "format: sileane", set()),
    "conf/synth/default.yaml": ("seed: 0", "seed: 1", {"synth"}),
    "conf/proposals/geometric.yaml": (
        "nms_iou: 0.9",
        "nms_iou: 0.8",
        {"masks", "features"} | SCORE,  # the others read it through the cache and features; score proposes live
    ),
    "conf/proposals/sam.yaml": ("points_per_side: 32", "points_per_side: 16", set()),
    "conf/proposals/sam_prompted.yaml": ("max_prompts: 256", "max_prompts: 128", set()),
    "conf/proposals/sam2.yaml": ("points_per_side: 32", "points_per_side: 16", set()),
    "conf/filter/sam_confidence.yaml": (
        "predicted_iou_above: 0.8",
        "predicted_iou_above: 0.7",
        SCORE | {"report"} | TUNE,
    ),  # Table 5 names it
    "conf/filter/none.yaml": ("stability_score_above: null", "stability_score_above: 0.5", set()),
    "conf/area/range.yaml": ("mode: range", "mode: upper_limit", SCORE | TUNE),
    "conf/area/upper_limit.yaml": ("mode: upper_limit", "mode: range", set()),
    "conf/area/gt_relative.yaml": ("mode: gt_relative", "mode: range", set()),
    "conf/report/default.yaml": ("overlay_frames: 6", "overlay_frames: 4", {"report"}),
    "conf/pick/default.yaml": (
        "disc_radius_mm: 10.0",
        "disc_radius_mm: 9.0",
        TRIALS | SCORE,
    ),
    "conf/trial/default.yaml": ("lift_height_mm: 100.0", "lift_height_mm: 90.0", TRIALS | SCORE),
    "conf/episodes/default.yaml": ("attempts_per_object: 2.0", "attempts_per_object: 3.0", SCORE | {"report"}),
    "conf/tune/default.yaml": ("trials_per_fold: 200", "trials_per_fold: 100", TUNE),
    "conf/cell_shift/default.yaml": ("seed: 1", "seed: 2", SCORE),
    # The executor changes no result: no stage tracks it, switching the default's kind included.
    "conf/executor/serial.yaml": ("kind: serial", "kind: processes\nworkers: 2", set()),
    "conf/executor/processes.yaml": ("workers: null", "workers: 2", set()),
    "conf/executor/ray.yaml": ("max_retries: 3", "max_retries: 1", set()),
    **{f"conf/weights/{c}.yaml": ("depth: 30", "depth: 31", SCORE) for c in CONFIGURATIONS},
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
        run_config_stage(pipeline_copy)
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
def committed_outputs_after(copy: Path) -> Iterator[None]:
    """For a test that runs the pipeline in the copy's workspace: after the block, even when an
    assertion in it failed, the committed outputs come back, from DVC's cache (`dvc checkout`,
    not a recomputation) and, for those git holds (`reports/`, `cache: false`, and the
    .gitignore files DVC extends for a new output), from the copy's git, and new outputs (of
    another backend) go, so that the copy is as `dvc repro` left it for the tests after it."""
    try:
        yield
    finally:
        checkout = dvc("checkout", "--force", cwd=copy)
        assert checkout.returncode == 0, checkout.stdout[-2000:] + checkout.stderr[-2000:]
        for command in (
            ["git", "checkout", "--", "reports", ":(glob)**/.gitignore"],
            ["git", "clean", "-fdq", "reports", "results", "data"],
        ):
            restored = subprocess.run(command, cwd=copy, capture_output=True, text=True)
            assert restored.returncode == 0, restored.stderr


@contextmanager
def rerun(copy: Path, relative: str, text: str) -> Iterator[Path]:
    """`edited`, for a test that reruns the pipeline with the edit (`committed_outputs_after`)."""
    with committed_outputs_after(copy), edited(copy, relative, text) as path:
        yield path


def test_a_weight_edit_reruns_the_score_stage_and_the_report_and_changes_only_its_results(
    pipeline_copy: Path,
) -> None:
    relative = "conf/weights/depth_var.yaml"
    text = (pipeline_copy / relative).read_text()
    outputs = sorted(p for p in (pipeline_copy / "results").rglob("*") if p.is_file())
    keep = {p: p.read_bytes() for p in outputs}
    with rerun(pipeline_copy, relative, text.replace("border: 0", "border: 3")):
        repro = dvc("repro", cwd=pipeline_copy)
        assert repro.returncode == 0, repro.stdout[-2000:] + repro.stderr[-2000:]
        results = pipeline_copy / "results" / "synthetic_bricks" / "geometric"
        changed = {p.relative_to(pipeline_copy / "results") for p, data in keep.items() if p.read_bytes() != data}
        shift = {p for p in changed if p.parts[0] == "cell_shift"}  # its rows of every configuration, depth_var's new
        listing = results / "score" / "configurations.json"  # every configuration's weights: depth_var's new
        assert json.loads(listing.read_text())["depth_var"]["border"] == 3
        changed -= shift | {listing.relative_to(pipeline_copy / "results")}
        assert changed and all("depth_var" in p.parts or p.stem == "depth_var" for p in changed), changed
        changed = {p.relative_to(results.relative_to(pipeline_copy / "results")) for p in changed}
        # the trial stage (the poses, then the trials) reruns only when the chosen masks changed
        downstream = {"trial"} if Path("chosen/depth_var.csv") in changed else set()
        assert ran_stages(repro.stdout) == {"config", "score", "report"} | downstream
    assert stale(pipeline_copy) == set()


def test_an_edit_of_a_report_module_reruns_the_report_only(pipeline_copy: Path) -> None:
    """The report's own module (no other stage imports it): DVC runs the config stage, which
    writes the code identities, then the report; nothing that reads frames or simulates."""
    relative = "binpick/report/tables.py"
    text = (pipeline_copy / relative).read_text()
    with rerun(pipeline_copy, relative, text + "\n# edited\n"):
        repro = dvc("repro", cwd=pipeline_copy)
        assert repro.returncode == 0, repro.stdout[-2000:] + repro.stderr[-2000:]
        assert ran_stages(repro.stdout) == {"config", "report"}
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


OPENBLAS_CORE_NAME = """
import ctypes, json, os
from pathlib import Path
import numpy
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
openblas = ctypes.CDLL(str(next(Path(numpy.__file__).parent.with_name("numpy.libs").glob("libscipy_openblas*"))))
openblas.scipy_openblas_get_corename64_.restype = ctypes.c_char_p
print(json.dumps({"dispatch": __cpu_dispatch__, "on": [f for f in __cpu_dispatch__ if __cpu_features__[f]],
                  "off": os.environ["NPY_DISABLE_CPU_FEATURES"].split(),
                  "openblas": openblas.scipy_openblas_get_corename64_().decode()}))
"""


@pytest.mark.stage
def test_the_pipeline_runs_the_same_floating_point_kernels_on_every_x86_cpu(tmp_path: Path) -> None:
    """stages/py turns off every NumPy loop above AVX2 and runs OpenBLAS's Haswell kernels where
    the CPU has AVX2 and FMA: an AVX-512 CPU otherwise writes other synthetic scenes (OpenBLAS)
    and other proposals (NumPy) than the committed dvc.lock's. So it does in a DVC experiment's
    temporary workspace (.dvc/tmp/exps/<name>/), with the project's .venv. A NumPy that renames
    its dispatch levels fails here, by name."""
    if platform.machine() != "x86_64":
        pytest.skip("the kernels are pinned on x86-64 only")
    (tmp_path / ".venv").symlink_to(Path(sys.executable).parents[1])
    launcher = tmp_path / ".dvc" / "tmp" / "exps" / "tmp1a2b" / "stages" / "py"
    launcher.parent.mkdir(parents=True)
    launcher.write_bytes((PROJECT / "stages" / "py").read_bytes())
    launcher.chmod(0o755)
    result = run([str(launcher), "-c", OPENBLAS_CORE_NAME], launcher.parents[1], venv_on_path=False)
    assert result.returncode == 0, result.stderr[-2000:]
    kernels = json.loads(result.stdout)
    assert kernels["off"] == [f for f in kernels["dispatch"] if f == "X86_V4" or f.startswith("AVX512")]
    assert set(kernels["on"]) <= {"X86_V3"}
    flags = set(Path("/proc/cpuinfo").read_text().split())
    if {"avx2", "fma"} <= flags:
        assert kernels["openblas"] == "Haswell"


def test_a_checkpoint_is_a_tracked_dependency_that_reaches_the_stages_that_propose(pipeline_copy: Path) -> None:
    checkpoint = pipeline_copy / "models" / "sam_vit_b_01ec64.pth"
    checkpoint.write_bytes(b"not a checkpoint")
    try:
        assert stale(pipeline_copy) == {"masks"} | SCORE  # its episodes and cell shift propose live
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


def test_the_whole_pipeline_runs_on_a_sam2_checkpoint_of_the_official_format(pipeline_copy: Path) -> None:
    """`dvc exp run -S proposals=sam2 -S proposals.checkpoint=...` in the workspace (a temporary
    one would lack the git-ignored checkpoint) on the tiny random SAM 2's weights, written as
    Meta's files hold them: every stage that reads proposals runs on them."""
    pytest.importorskip("sam2")
    from tests.tiny_sam2 import TINY_SAM2_OVERRIDES, build_tiny_sam2, write_official_checkpoint

    checkpoint = write_official_checkpoint(build_tiny_sam2(seed=0), pipeline_copy / "models" / "tiny_sam2.pt")
    tiny = "[" + ",".join(f"'{override}'" for override in TINY_SAM2_OVERRIDES) + "]"
    settings = [
        "proposals=sam2",
        "proposals.checkpoint=models/tiny_sam2.pt",
        f"proposals.hydra_overrides_extra={tiny}",
        "proposals.generator.points_per_side=2",
        "proposals.generator.pred_iou_thresh=0",
        "proposals.generator.stability_score_thresh=0",
    ]
    params = (pipeline_copy / "params.yaml").read_text()
    try:
        with committed_outputs_after(pipeline_copy), edited(pipeline_copy, "params.yaml", params):
            result = dvc("exp", "run", *(a for s in settings for a in ("-S", s)), cwd=pipeline_copy)
            assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
            ran = ran_stages(result.stdout)
            assert {"masks", "proposal_quality", "features", "score", "trial", "report"} <= ran
            assert "SAM 2 sam2.1_hiera_t (`sam2`)" in (pipeline_copy / "reports/synthetic_bricks/README.md").read_text()
    finally:
        checkpoint.unlink()
    assert stale(pipeline_copy) == set()


def test_an_experiment_runs_as_a_dvc_experiment_shown_with_its_metrics(pipeline_copy: Path) -> None:
    """A point of a sweep: depth_var's area weight (a configuration no episode or unfiltered run
    reads) by `dvc exp run --temp -S`: it reruns the score stage and the report, and the trial
    stage when the chosen masks changed, and shows in `dvc exp show` and `dvc metrics diff`."""
    result = dvc("exp", "run", "--temp", "-n", "area-5", "-S", "configurations.depth_var.area=5", cwd=pipeline_copy)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert ran_stages(result.stdout) - {"trial"} == {"score", "report"}
    shown = dvc("exp", "show", "--json", cwd=pipeline_copy)
    assert shown.returncode == 0, shown.stderr
    experiments = {e["name"]: e for row in json.loads(shown.stdout) for e in row.get("experiments") or []}
    assert "area-5" in experiments
    diff = dvc("metrics", "diff", "HEAD", "area-5", "--json", cwd=pipeline_copy)
    assert diff.returncode == 0, diff.stderr
    changed = json.loads(diff.stdout)
    depth_var = changed["results/synthetic_bricks/geometric/metrics/score/depth_var.json"]
    assert "best.f1" in depth_var and depth_var["best.f1"]["old"] != depth_var["best.f1"]["new"]
    assert not any("weights" in key or "filter" in key for key in depth_var)  # metrics files hold metrics only
    assert not any("final" in path for path in changed)  # another configuration's metrics did not move
    assert stale(pipeline_copy) == set()  # --temp: the workspace is untouched


def test_a_prefilter_edit_reruns_the_filtered_score_stages_and_the_report_only(pipeline_copy: Path) -> None:
    """Table 5 (both settings) changes, and Table 11 where the chosen masks changed (on the small
    data they may not); Table 3 (no pre-filter) keeps its inputs."""
    relative = "conf/filter/sam_confidence.yaml"
    reports = pipeline_copy / "reports" / "synthetic_bricks" / "tables"
    before = {name: (reports / name).read_bytes() for name in ("table3.csv", "table5.csv", "table11.csv")}
    text = (pipeline_copy / relative).read_text()
    with rerun(pipeline_copy, relative, text.replace("stability_score_above: 0.9", "stability_score_above: 0.8")):
        repro = dvc("repro", cwd=pipeline_copy)
        assert repro.returncode == 0, repro.stdout[-2000:] + repro.stderr[-2000:]
        expected = {"config", "score", "report"} | TUNE  # cell_shift.filter is this file too
        assert ran_stages(repro.stdout) - {"trial"} == expected
        changed = {name for name, data in before.items() if (reports / name).read_bytes() != data}
        assert "table5.csv" in changed and "table3.csv" not in changed
        assert "stability_score > 0.8" in (reports / "table5.md").read_text()
    assert stale(pipeline_copy) == set()
