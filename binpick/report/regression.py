"""Guard against metric regressions: compare a run's metrics with the committed baseline.

Tracked (all higher-is-better): per weight configuration the best mask's mean IoU,
precision, recall, F1 and pickable rate; the topmost mask's mean F1; the proposer's mean
best IoU (thesis Table 1, instances at least half visible). A metric fails when it is
worse than its baseline by more than `TOLERANCE` (absolute), or missing.

    python -m binpick.report.regression check    # exit 1 and name every regressed metric
    python -m binpick.report.regression update   # write the current metrics as the new baseline

Run from the project root after `dvc repro`; the baseline is
`baselines/<dataset>_<backend>.json` (committed). Both refuse to compare results that are
out of date: when `dvc status` names a stale stage, they fail naming it.
"""

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

from binpick.core.compose import PARAMS_FILE, load_params
from binpick.core.paths import proposal_quality_paths, score_metrics_path
from binpick.scoring.scorer import SUMMARY_METRICS

TOLERANCE = 0.01  # absolute: metrics are means in [0, 1] over 30 frames


def tracked_metrics(project: Path, dataset: str, backend: str, configurations: list[str]) -> dict[str, float | None]:
    """Flat `name -> value` of the tracked metrics of a finished run (None where a file or value is missing)."""
    values: dict[str, float | None] = {}
    for configuration in configurations:
        path = project / score_metrics_path(dataset, backend, configuration)
        metrics = json.loads(path.read_text()) if path.is_file() else {}
        for m in SUMMARY_METRICS:
            values[f"{configuration}/best.{m}"] = metrics.get("best", {}).get(m)
        values[f"{configuration}/topmost.f1"] = metrics.get("topmost", {}).get("f1")
    quality = project / proposal_quality_paths(dataset, backend)[0]
    summary = json.loads(quality.read_text()) if quality.is_file() else {}
    values["proposal_quality/visible_0.5.mean_best_iou"] = summary.get("visible_0.5", {}).get("mean_best_iou")
    return values


def regressions(current: dict[str, float | None], baseline: dict[str, float | None], tolerance: float) -> list[str]:
    """One line per tracked baseline metric that is missing now or worse by more than `tolerance`."""
    lines = []
    for name, base in sorted(baseline.items()):
        now = current.get(name)
        if base is None:
            continue
        if now is None or (isinstance(now, float) and math.isnan(now)):
            lines.append(f"{name}: missing (baseline {base:.4f})")
        elif now < base - tolerance:
            lines.append(
                f"{name}: {now:.4f}, worse than the baseline {base:.4f} by {base - now:.4f} (tolerance {tolerance})"
            )
    return lines


def baseline_path(project: Path, dataset: str, backend: str) -> Path:
    return project / "baselines" / f"{dataset}_{backend}.json"


def stale_stages(project: Path) -> list[str]:
    """The stages `dvc status` says are out of date (changed dependencies, params or outputs)."""
    result = subprocess.run(
        [sys.executable, "-m", "dvc", "status", "--json"], cwd=project, capture_output=True, text=True
    )
    if result.returncode != 0:
        raise RuntimeError(f"dvc status failed in {project}: {result.stderr.strip()}")
    return sorted(json.loads(result.stdout or "{}"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=["check", "update"])
    parser.add_argument("--project", type=Path, default=Path("."), help="project root (default: here)")
    parser.add_argument("--tolerance", type=float, default=TOLERANCE)
    args = parser.parse_args(argv)
    stale = stale_stages(args.project)
    if stale:
        print(f"results are out of date, stale stage(s): {', '.join(stale)}; run `dvc repro` first", file=sys.stderr)
        return 2
    config = load_params(args.project / PARAMS_FILE)  # the run the results come from
    dataset, backend = config.dataset.name, config.proposals.backend
    current = tracked_metrics(args.project, dataset, backend, list(config.configurations))
    path = baseline_path(args.project, dataset, backend)
    if args.action == "update":
        absent = [k for k, v in current.items() if v is None]
        if absent:
            print(
                f"cannot update {path}: metrics missing ({', '.join(absent)}); run `dvc repro` first", file=sys.stderr
            )
            return 2
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(current, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(current)} baseline metrics to {path}")
        return 0
    if not path.is_file():
        print(f"no baseline at {path}: run `python -m binpick.report.regression update`", file=sys.stderr)
        return 2
    failures = regressions(current, json.loads(path.read_text()), args.tolerance)
    if failures:
        print(f"{len(failures)} metric(s) regressed against {path}:\n  " + "\n  ".join(failures), file=sys.stderr)
        return 1
    print(f"all {len(current)} tracked metrics within {args.tolerance} of the baseline {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
