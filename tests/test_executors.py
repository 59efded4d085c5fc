"""The masks stage's executors (serial, local worker processes, Ray on a real local cluster of
2 CPUs): byte-identical cache files, a failing frame fails alone, lost workers, resuming an
interrupted or killed run, the `executor` config group."""

import json
import logging
import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from omegaconf.errors import ConfigKeyError

from binpick.core.config import (
    EXECUTOR_SCHEMAS,
    ConfigValueError,
    RayExecutorConfig,
    Sam2GeneratorConfig,
    SamGeneratorConfig,
)
from binpick.core.files import TEMPORARY_MARK
from binpick.core.frame import Frame, Intrinsics
from binpick.core.paths import proposals_dir
from binpick.proposals.executors import (
    FrameExecutor,
    MakeProposer,
    ProcessExecutor,
    Propose,
    RayExecutor,
    SerialExecutor,
    WorkerStartError,
)
from binpick.proposals.identity import proposer_identity
from binpick.proposals.records import MaskRecord, make_record
from binpick.proposals.runner import (
    FramesFailed,
    build_proposer,
    for_workers,
    make_executor,
    propose_dataset,
    raise_if_failed,
)
from tests.conftest import PROJECT, composed, stage

H, W = 120, 160
IDS = [f"f{i}" for i in range(6)]
KEY = {"backend": "square", "k": 1}  # the proposer identity of SquareProposer runs
RAY_CPUS = 2


@pytest.fixture(scope="module")
def ray_cluster() -> None:
    """One real local Ray cluster of 2 CPUs for the module (starting one takes seconds). Its
    workers import this module (the proposers below) from the project root."""
    ray = pytest.importorskip("ray")  # not at the top: worker processes import this module for its proposers

    ray.init(num_cpus=RAY_CPUS, include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": str(PROJECT)}})
    yield
    ray.shutdown()


def scene(frame_id: str) -> Frame:
    """A 160x120 RGB-D frame with ground truth: a floor 1 m away and three raised blocks
    (4 cm) placed and coloured by the frame's number, noisy colours."""
    index = int(frame_id[1:])
    rng = np.random.default_rng(index)
    depth = np.full((H, W), 1.0, dtype=np.float32)
    rgb = rng.integers(80, 100, (H, W, 3), dtype=np.uint8)
    for block in range(3):
        y0, x0 = 10 + 30 * block + index % 3 * 4, 15 + 40 * block + index * 3
        depth[y0 : y0 + 22, x0 : x0 + 30] = 0.96
        rgb[y0 : y0 + 22, x0 : x0 + 30] = (60 * block + 40, 200 - index * 20, 120)
    depth[5:8, 5:8] = np.nan
    return Frame(frame_id, rgb, depth, Intrinsics(W, H, 200.0, 200.0, W / 2, H / 2), ())


class SquareProposer:
    """One square per frame, placed by the frame's number; optionally slow, raising or killing
    its process on one frame, and noting its worker's pid in `pid_dir`."""

    def __init__(
        self,
        fail_on: str | None = None,
        exit_on: str | None = None,
        exit_once_marker: str | None = None,
        delay_s: float = 0.0,
        pid_dir: str | None = None,
    ) -> None:
        self.fail_on, self.exit_on, self.exit_once_marker, self.delay_s = fail_on, exit_on, exit_once_marker, delay_s
        if pid_dir is not None:
            (Path(pid_dir) / str(os.getpid())).touch()

    def __call__(self, frame: Frame) -> list[MaskRecord]:
        time.sleep(self.delay_s)
        if frame.frame_id == self.fail_on:
            raise ValueError(f"cannot propose {frame.frame_id}")
        if frame.frame_id == self.exit_on:
            marker = Path(self.exit_once_marker) if self.exit_once_marker else None
            if marker is None or not marker.exists():  # with a marker: die on the first attempt only
                if marker is not None:
                    marker.touch()
                os._exit(3)  # the worker process dies on this frame, as on a segfault or the OOM killer
        mask = np.zeros(frame.shape, bool)
        offset = int(frame.frame_id[1:])
        mask[offset : offset + 10, 2 * offset : 2 * offset + 12] = True
        return [make_record(mask, 0.9, 0.95, [[5.0, 5.0]], [0, 0, W, H], "geometric")]


def tiny_sam_proposer(generator: SamGeneratorConfig) -> Propose:
    """SAM's automatic mask generator on the tiny random-weight SAM of tests/tiny_sam.py."""
    from binpick.proposals.sam import SamAutomaticProposer
    from tests.tiny_sam import build_tiny_sam

    return SamAutomaticProposer(build_tiny_sam(seed=0), generator).propose


def tiny_sam2_proposer(generator: Sam2GeneratorConfig) -> Propose:
    """SAM 2's automatic mask generator on the tiny random-weight SAM 2 of tests/tiny_sam2.py."""
    from binpick.proposals.sam2 import Sam2AutomaticProposer
    from tests.tiny_sam2 import build_tiny_sam2

    return Sam2AutomaticProposer(build_tiny_sam2(seed=0), generator).propose


def executor(
    kind: str, make_proposer: MakeProposer, max_retries: int = 3, model_actors: bool = False, actors: int | None = None
) -> FrameExecutor:
    """An executor of `kind` building its proposer with `make_proposer` (Ray: the module's cluster)."""
    if kind == "serial":
        return SerialExecutor(make_proposer())
    if kind == "processes":
        return ProcessExecutor(2, make_proposer)
    return RayExecutor(RayExecutorConfig("ray", None, RAY_CPUS, max_retries, 0.0, actors), make_proposer, model_actors)


def run(propose: Propose | FrameExecutor, cache: Path, load=scene, key: dict = KEY, ids: list[str] = IDS):
    return propose_dataset(ids, load, propose, key, cache)


def files(cache: Path) -> dict[str, bytes]:
    """Every file of a cache folder, hidden ones included, by name."""
    return {path.name: path.read_bytes() for path in sorted(cache.iterdir())} if cache.is_dir() else {}


EXECUTORS = ["serial", "processes", "ray"]


@pytest.fixture(params=["serial", *(pytest.param(name, marks=pytest.mark.stage) for name in EXECUTORS[1:])])
def kind(request: pytest.FixtureRequest) -> str:
    """Each executor; Ray's with the module's cluster running."""
    if request.param == "ray":
        request.getfixturevalue("ray_cluster")
    return request.param


def test_every_executor_writes_the_same_bytes_with_the_geometric_proposer(tmp_path: Path, ray_cluster) -> None:
    geometric = composed("proposals=geometric").proposals
    key = proposer_identity(geometric)
    runs = {
        name: run(executor(name, partial(build_proposer, geometric)), tmp_path / name, key=key) for name in EXECUTORS
    }
    serial = files(tmp_path / "serial")
    assert sorted(serial) == [f"{i}.json" for i in IDS]
    assert all(json.loads(data)["records"] for data in serial.values())  # the frames have proposals
    for name, result in runs.items():
        assert files(tmp_path / name) == serial, name  # byte for byte, no temporary file left
        assert result.computed == IDS and list(result.seconds) == IDS and result.failed == {}, name


def test_sam_on_ray_model_actors_writes_the_same_bytes_as_serial(tmp_path: Path, ray_cluster) -> None:
    """The SAM path on Ray: an actor (on a CPU here, `gpus_per_actor` 0) loads the model once and takes the frames."""
    pytest.importorskip("segment_anything")  # the sam extra
    generator = composed("proposals=sam").proposals.generator
    generator.points_per_side, generator.pred_iou_thresh, generator.stability_score_thresh = 4, 0.0, 0.0
    make_proposer = partial(tiny_sam_proposer, generator)
    serial = run(executor("serial", make_proposer), tmp_path / "serial", ids=IDS[:2])
    actors = run(executor("ray", make_proposer, model_actors=True, actors=1), tmp_path / "ray", ids=IDS[:2])
    assert serial.computed == actors.computed == IDS[:2]
    assert files(tmp_path / "ray") == files(tmp_path / "serial")
    assert all(json.loads(data)["records"] for data in files(tmp_path / "serial").values())


def test_sam2_on_worker_processes_and_ray_model_actors_writes_the_same_bytes_as_serial(
    tmp_path: Path, ray_cluster
) -> None:
    pytest.importorskip("sam2")  # the sam extra
    generator = composed("proposals=sam2").proposals.generator
    generator.points_per_side, generator.pred_iou_thresh, generator.stability_score_thresh = 2, 0.0, 0.0
    make_proposer = partial(tiny_sam2_proposer, generator)
    serial = run(executor("serial", make_proposer), tmp_path / "serial", ids=IDS[:2])
    processes = run(executor("processes", make_proposer), tmp_path / "processes", ids=IDS[:2])
    actors = run(executor("ray", make_proposer, model_actors=True, actors=1), tmp_path / "ray", ids=IDS[:2])
    assert serial.computed == processes.computed == actors.computed == IDS[:2]
    assert files(tmp_path / "processes") == files(tmp_path / "serial") == files(tmp_path / "ray")
    assert all(json.loads(data)["records"] for data in files(tmp_path / "serial").values())


def test_a_frame_whose_proposer_raises_fails_alone_named_and_counted(kind: str, tmp_path: Path, caplog) -> None:
    caplog.set_level(logging.INFO)
    cache = tmp_path / "cache"
    failing = run(executor(kind, partial(SquareProposer, fail_on="f2")), cache)
    assert failing.computed == ["f0", "f1", "f3", "f4", "f5"] and list(failing.failed) == ["f2"]
    assert failing.failed["f2"].startswith("ValueError: cannot propose f2 (test_executors.py:")
    assert "f2.json" not in files(cache) and len(files(cache)) == 5
    assert f"{cache / 'f2.json'}: not written, proposing frame f2 failed: ValueError" in caplog.text
    assert "1 failed" in caplog.text
    with pytest.raises(FramesFailed, match=r"1 frames failed.*f2\.json: ValueError: cannot propose f2"):
        raise_if_failed(failing, cache)
    again = run(executor(kind, SquareProposer), cache)
    assert again.computed == ["f2"] and again.reused == ["f0", "f1", "f3", "f4", "f5"]
    raise_if_failed(again, cache)


@pytest.mark.stage
def test_a_worker_process_that_dies_fails_only_its_frame(tmp_path: Path) -> None:
    result = run(executor("processes", partial(SquareProposer, exit_on="f1")), tmp_path / "cache")
    assert list(result.failed) == ["f1"] and "died on this frame (exit code 3)" in result.failed["f1"]
    assert result.computed == ["f0", "f2", "f3", "f4", "f5"]  # a new worker took the dead one's place


def test_ray_resubmits_a_frame_whose_worker_was_lost_up_to_max_retries(tmp_path: Path, ray_cluster) -> None:
    once = partial(SquareProposer, exit_on="f1", exit_once_marker=str(tmp_path / "died"))
    retried = run(executor("ray", once, max_retries=1), tmp_path / "retried")
    assert (tmp_path / "died").exists() and retried.computed == IDS and retried.failed == {}
    lost = run(executor("ray", partial(SquareProposer, exit_on="f1"), max_retries=0), tmp_path / "lost")
    assert list(lost.failed) == ["f1"] and lost.computed == ["f0", "f2", "f3", "f4", "f5"]
    assert "failed on Ray (a lost worker is retried up to executor.max_retries=0 times)" in lost.failed["f1"]
    assert "WorkerCrashedError" in lost.failed["f1"]


def test_a_lost_model_actor_is_restarted_and_its_frame_retried(tmp_path: Path, ray_cluster) -> None:
    once = partial(SquareProposer, exit_on="f1", exit_once_marker=str(tmp_path / "died"))
    result = run(executor("ray", once, max_retries=1, model_actors=True, actors=2), tmp_path / "cache")
    assert (tmp_path / "died").exists() and result.computed == IDS and result.failed == {}


def interrupted_at(index: int):
    """A frame loader that is interrupted (Ctrl-C in the driver) when asked for frame `index`."""

    def load(frame_id: str) -> Frame:
        if frame_id == IDS[index]:
            raise KeyboardInterrupt
        return scene(frame_id)

    return load


def test_an_interrupted_run_keeps_its_finished_frames_and_a_rerun_reuses_every_one(kind: str, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    with pytest.raises(KeyboardInterrupt):
        run(executor(kind, SquareProposer), cache, load=interrupted_at(4))
    finished = sorted(files(cache))
    assert 1 <= len(finished) <= 4 and not [name for name in finished if TEMPORARY_MARK in name]
    resumed = run(executor(kind, SquareProposer), cache)
    assert resumed.reused == [Path(name).stem for name in finished]
    assert sorted(resumed.computed + resumed.reused) == IDS
    run(SquareProposer(), tmp_path / "reference")
    assert files(cache) == files(tmp_path / "reference")


KILLED_DRIVER = """
import sys
from functools import partial
from binpick.proposals.executors import ProcessExecutor
from tests.test_executors import IDS, KEY, SquareProposer, scene
from binpick.proposals.runner import propose_dataset
make = partial(SquareProposer, delay_s=0.25, pid_dir=sys.argv[2])
propose_dataset(IDS, scene, ProcessExecutor(2, make), KEY, sys.argv[1])
"""


@pytest.mark.stage
def test_killing_the_driver_loses_only_the_frames_in_flight(tmp_path: Path) -> None:
    cache, pids = tmp_path / "cache", tmp_path / "pids"
    pids.mkdir()
    driver = subprocess.Popen(
        [sys.executable, "-c", KILLED_DRIVER, str(cache), str(pids)],
        cwd=PROJECT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while len(list(cache.glob("*.json"))) < 2 and time.monotonic() < deadline and driver.poll() is None:
        time.sleep(0.02)
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    finished = sorted(path.stem for path in cache.glob("*.json"))
    assert 2 <= len(finished) < len(IDS)
    workers = [int(path.name) for path in pids.iterdir()]
    assert len(workers) == 2
    while any(Path(f"/proc/{pid}").exists() for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)  # a worker notices the dead driver when it next talks to it
    assert not any(Path(f"/proc/{pid}").exists() for pid in workers), "worker processes outlived the driver"
    resumed = run(SquareProposer(), cache)
    assert (
        resumed.reused == finished and sorted(resumed.computed + finished) == IDS and resumed.removed_temporaries == []
    )


@pytest.mark.stage
def test_a_worker_that_cannot_build_the_proposer_stops_the_run(tmp_path: Path) -> None:
    with pytest.raises(WorkerStartError, match="could not build the proposer: TypeError"):
        run(ProcessExecutor(2, partial(SquareProposer, unknown_option=1)), tmp_path / "cache")


@pytest.mark.parametrize("option", sorted(EXECUTOR_SCHEMAS))
def test_every_executor_option_composes_into_its_schema_and_builds(option: str) -> None:
    assert sorted(p.stem for p in (PROJECT / "conf" / "executor").glob("*.yaml")) == sorted(EXECUTOR_SCHEMAS)
    if option == "ray":
        pytest.importorskip("ray")  # the ray extra
    config = composed(f"executor={option}")
    assert type(config.executor) is EXECUTOR_SCHEMAS[option] and config.executor.kind == option
    built = make_executor(config.executor, config.proposals)
    assert (
        isinstance(built, FrameExecutor)
        and type(built) is {"serial": SerialExecutor, "processes": ProcessExecutor, "ray": RayExecutor}[option]
    )
    assert composed().executor.kind == "serial"  # the default


def test_workers_build_sam_from_the_checkpoint_s_absolute_path() -> None:
    """A Ray worker on another node does not run in the stage's folder; the cache's identity keeps the path."""
    sam = composed("proposals=sam", "proposals.checkpoint=models/sam_vit_b_01ec64.pth").proposals
    assert for_workers(sam).checkpoint == str(Path.cwd() / "models" / "sam_vit_b_01ec64.pth")
    assert sam.checkpoint == "models/sam_vit_b_01ec64.pth"
    geometric = composed().proposals
    assert for_workers(geometric) == geometric


def test_a_sam_backend_or_ray_without_its_extra_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    """The default install has neither (pyproject.toml's extras `sam` and `ray`): choosing one
    raises, before any frame or worker, one line naming the choice and what to install."""
    monkeypatch.setitem(sys.modules, "segment_anything", None)  # importing it fails as if it were not installed
    monkeypatch.setitem(sys.modules, "ray", None)
    for backend in ("sam", "sam_prompted"):
        proposals = composed(f"proposals={backend}", "proposals.checkpoint=models/sam_vit_b_01ec64.pth").proposals
        for executor in sorted(EXECUTOR_SCHEMAS):
            with pytest.raises(
                ConfigValueError,
                match=rf"config value proposals.backend={backend}: needs the "
                r"optional dependencies of binpick\[sam\]",
            ) as error:
                make_executor(composed(f"executor={executor}").executor, proposals)
            assert "pip install -e '.[sam]'" in str(error.value) and "\n" not in str(error.value)
    with pytest.raises(ConfigValueError, match=r"config value executor.kind=ray: .*binpick\[ray\].*'.\[ray\]'"):
        make_executor(composed("executor=ray").executor, composed().proposals)
    assert isinstance(make_executor(composed("executor=processes").executor, composed().proposals), ProcessExecutor)


def test_a_ray_client_address_without_rays_client_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("ray")
    monkeypatch.setitem(sys.modules, "grpc", None)  # Ray installed without its client, as binpick[ray] installs it
    config = composed("executor=ray", "executor.address=ray://head:10001").executor
    with pytest.raises(ConfigValueError, match=r"executor.address: ray://head:10001 connects through Ray's client"):
        make_executor(config, composed().proposals)


@pytest.mark.stage
def test_the_masks_stage_without_the_sam_extra_ends_in_one_line(tiny_sileane: Path, tmp_path: Path) -> None:
    (tmp_path / "sitecustomize.py").write_text("import sys\nsys.modules['segment_anything'] = None\n")
    result = subprocess.run(
        [
            sys.executable,
            str(PROJECT / "stages" / "masks.py"),
            "dataset=sileane",
            f"dataset.root={tiny_sileane}",
            "proposals=sam",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env=os.environ | {"PYTHONPATH": str(tmp_path)},
    )
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith(
        "masks: error: config value proposals.backend=sam: needs the optional dependencies of binpick[sam]"
    )
    assert not (tmp_path / "data").exists()  # nothing proposed


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("executor=processes executor.workers=0", "executor.workers"),
        ("executor=ray executor.max_retries=-1", "executor.max_retries"),
        ("executor=ray executor.gpus_per_actor=-1", "executor.gpus_per_actor"),
        ("executor=ray executor.actors=0", "executor.actors"),
        ("executor=ray executor.num_cpus=0", "executor.num_cpus"),
        ("executor.kind=threads", "executor.kind"),
    ],
)
def test_out_of_range_executor_values_are_refused_naming_the_key(override: str, key: str) -> None:
    with pytest.raises(ConfigValueError, match=f"config value {key}"):
        composed(*override.split())


def test_an_unknown_executor_key_is_refused() -> None:
    with pytest.raises(ConfigKeyError, match="workers"):
        composed("+executor.workers=2")  # serial has no workers


def stage_ok(script: str, cwd: Path, *overrides: str) -> subprocess.CompletedProcess:
    result = stage(script, *overrides, cwd=cwd)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    return result


@pytest.mark.stage
def test_the_masks_stage_and_its_downstream_are_byte_identical_whatever_executor(
    tiny_sileane: Path, tmp_path: Path
) -> None:
    """The stage as DVC runs it, on a Siléane folder: serial, 2 worker processes, a local Ray
    cluster of 2 CPUs started (and stopped) by the stage; then the proposal_quality stage."""
    dataset = ["dataset=sileane", f"dataset.root={tiny_sileane}"]
    outputs = {}
    for name, overrides in {
        "serial": [],
        "processes": ["executor=processes", "executor.workers=2"],
        "ray": ["executor=ray", "executor.num_cpus=2"],
    }.items():
        work = tmp_path / name
        work.mkdir()
        stage_ok("masks", work, *dataset, *overrides)
        stage_ok("proposal_quality", work, *dataset)
        log = json.loads((work / "logs/masks/sileane/geometric.json").read_text())
        assert log["executor"]["kind"] == name and log["computed"] == ["brick_0_000", "brick_0_001"]
        outputs[name] = {
            str(p.relative_to(work)): p.read_bytes()
            for folder in ("data", "reports")
            for p in sorted((work / folder).rglob("*"))
            if p.is_file()
        }
    assert outputs["processes"] == outputs["serial"] and outputs["ray"] == outputs["serial"]
    assert str(proposals_dir("sileane", "geometric") / "brick_0_000.json") in outputs["serial"]
    assert "reports/sileane/proposal_quality_geometric.json" in outputs["serial"]
