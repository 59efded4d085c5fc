"""Weights tuned on some scenes and evaluated on others (beyond the thesis, which set its weights by hand).

Tuning on the frames one reports inflates any number, so the tuned configuration is only
ever reported on frames it was not tuned on:

- *Folds* (`scene_folds`): the frames' distinct scenes (`Frame.scene`; one frame each for
  Siléane and capture data, a BOP scene's views together) are shuffled with the seed and
  dealt round-robin into k folds; a frame belongs to its scene's fold.
- *Objective* (`tuning_objective`): over the evaluated training frames, `(1 - s) * mean F1
  + s * pickable rate` of the best mask (s = `tune.pickable_share`; the pickable rate over
  the frames that define it, as the scorer's; with none, the objective is the mean F1).
- *Search* (`tune_weights`): Optuna's TPE sampler (seeded), `tune.trials_per_fold` trials;
  each trial draws the weights of `tune.max_weight` uniformly in [0, max], the others are
  `tune.fixed_weight`'s; the best trial's weights win (the first on ties). A trial costs the
  objective's evaluation and Optuna's sampler; the tunings of a run share the machine's cores
  (`tune_many`; benchmarks/tune_speed.py).
- *Cross-validation* (`cross_validate`): for each fold, weights tuned on the other folds (and
  the weights tuned on every frame beside them); `cross_validated_rows` chooses each frame's
  mask with the weights of its fold.
"""

import logging
from dataclasses import dataclass
from functools import partial

import numpy as np
import pandas as pd

from binpick.core.config import Config, TuneConfig
from binpick.core.processes import at_once
from binpick.scoring.features import read_proposer_features
from binpick.scoring.scorer import WEIGHT_NAMES, Candidates, best_rows, candidates, per_frame_table, pickable


def tuning_candidates(config: Config) -> tuple[Candidates, list[str]]:
    """The candidates of `config`'s features table (`read_proposer_features`) and each frame's scene."""
    table, metadata = read_proposer_features(config)
    return candidates(table, metadata["frames"], config.filter, config.area), [f["scene"] for f in metadata["frames"]]


NO_EVALUATED_FRAME = "no evaluated frame (ground truth and a candidate) to tune on"


def too_few_scenes(scenes: list[str], k: int) -> str | None:
    """Why `scenes` (one per frame) cannot be dealt into k folds; None when they can."""
    distinct = len(set(scenes))
    return f"{distinct} scene(s) cannot be dealt into {k} folds (tune.folds)" if distinct < k else None


def untunable_reason(c: Candidates, scenes: list[str], tune: TuneConfig) -> str | None:
    """Why the frames cannot be tuned on in `tune.folds` folds (`too_few_scenes`, or no evaluated
    frame), None when they can: a BOP scene's views count as one scene."""
    return too_few_scenes(scenes, tune.folds) or (None if c.evaluated.any() else NO_EVALUATED_FRAME)


def scene_folds(scenes: list[str], k: int, seed: int) -> np.ndarray:
    """(F,) the fold in [0, k) of each frame, from its scene (`scenes` (F,), one per frame).

    Raises ValueError when there are fewer distinct scenes than folds (`too_few_scenes`)."""
    shortage = too_few_scenes(scenes, k)
    if shortage is not None:
        raise ValueError(shortage)
    distinct = list(dict.fromkeys(scenes))
    order = np.random.default_rng(seed).permutation(len(distinct))
    fold_of_scene = {distinct[j]: position % k for position, j in enumerate(order)}
    return np.array([fold_of_scene[s] for s in scenes], dtype=np.int64)


def tuning_objective(c: Candidates, weights: np.ndarray, frames: np.ndarray, pickable_share: float) -> float:
    """`(1 - s) * mean F1 + s * pickable rate` of the best masks under `weights` (9,) over the
    evaluated frames among `frames` ((F,) bool over `c.frame_ids`); NaN when none is evaluated."""
    chosen = best_rows(c, weights)[c.evaluated & frames[c.candidate_frames]]
    if not chosen.size:
        return float("nan")
    f1 = float(np.mean(c.metrics["f1"][chosen]))
    rate = pickable(c, chosen)
    rate = rate[~np.isnan(rate)]
    return f1 if not rate.size else (1 - pickable_share) * f1 + pickable_share * float(rate.mean())


def search_space(max_weight: dict[str, float]) -> dict:
    """Name -> Optuna distribution of each tuned weight, uniform in [0, max], in `max_weight`'s order."""
    from optuna.distributions import FloatDistribution

    return {f"weights.{name}": FloatDistribution(0.0, float(high)) for name, high in max_weight.items()}


def trial_weights(tune: TuneConfig, params: dict[str, float]) -> np.ndarray:
    """(9,) in WEIGHT_NAMES order: `tune.fixed_weight`'s weights and a trial's `params`
    ({"weights.<name>": value}, one per key of `tune.max_weight`)."""
    values = dict(tune.fixed_weight) | {key.removeprefix("weights."): value for key, value in params.items()}
    return np.array([float(values[name]) for name in WEIGHT_NAMES])


@dataclass(frozen=True)
class Tuning:
    """The outcome of one tuning: the best weights (9,), their objective on the training frames,
    and every trial's objective in order."""

    weights: np.ndarray
    objective: float
    trial_objectives: list[float]


def tune_weights(c: Candidates, frames: np.ndarray, tune: TuneConfig) -> Tuning:
    """TPE over `tune.max_weight` maximising `tuning_objective` on `frames` ((F,) bool).

    Raises ValueError when no training frame is evaluated (the objective is undefined)."""
    logging.getLogger("alembic").setLevel(logging.WARNING)  # optuna's storage backend logs its set-up at import
    import optuna

    if not (c.evaluated & frames[c.candidate_frames]).any():
        raise ValueError(NO_EVALUATED_FRAME)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=tune.seed), direction="maximize")
    space = search_space(tune.max_weight)
    for _ in range(tune.trials_per_fold):
        trial = study.ask(space)
        study.tell(trial, tuning_objective(c, trial_weights(tune, trial.params), frames, tune.pickable_share))
    best = study.best_trial
    return Tuning(trial_weights(tune, best.params), float(best.value), [float(t.value) for t in study.trials])


def tune_many(c: Candidates, frame_sets: list[np.ndarray], tune: TuneConfig) -> list[Tuning]:
    """`tune_weights` on each of `frame_sets` ((F,) bool each), in order: each tuning in a process
    of its own, as many at once as the machine has cores (`binpick.core.processes.at_once`).
    Every tuning is seeded, so the result is the one of the tunings one after another."""
    return at_once([partial(tune_weights, c, frames, tune) for frames in frame_sets])


def cross_validate(c: Candidates, folds: np.ndarray, tune: TuneConfig) -> tuple[list[Tuning], Tuning]:
    """One tuning per fold k of `folds` ((F,) fold per frame), on every frame outside fold k, and
    the tuning on every frame (the `tuned` configuration), all at once (`tune_many`)."""
    *per_fold, everything = tune_many(
        c, [*(folds != k for k in range(tune.folds)), np.ones(len(c.frame_ids), dtype=bool)], tune
    )
    return per_fold, everything


def cross_validated_rows(c: Candidates, folds: np.ndarray, fold_weights: np.ndarray) -> np.ndarray:
    """(F',) each frame's best candidate row under the weights of its fold (`fold_weights` (k, 9))."""
    rows = best_rows(c, fold_weights)  # (F', k)
    return rows[np.arange(len(c.candidate_frames)), folds[c.candidate_frames]]


def cross_validated_per_frame(c: Candidates, folds: np.ndarray, fold_weights: np.ndarray) -> pd.DataFrame:
    """The score stage's per-frame table (`per_frame_table`) of the cross-validated choices: each
    frame's row as its fold's weights (`fold_weights` (k, 9)) give it, and its `fold`."""
    table = per_frame_table(c, fold_weights[0])
    for k in range(1, len(fold_weights)):
        in_fold = folds == k
        table.loc[in_fold] = per_frame_table(c, fold_weights[k]).loc[in_fold]
    return table.assign(fold=folds)
