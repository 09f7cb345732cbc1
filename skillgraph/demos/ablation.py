"""The ablation table: each RASNet component off in turn, trained and evaluated alike.

    skillgraph ablate side_grasp --robot aloha --trials 20 [--variant rope --variant gsm ...]

Each variant is the ``grounded`` training preset with one switch changed (:data:`VARIANTS`),
trained by :func:`~skillgraph.demos.training.train_skill` on the same demonstrations, split,
seed and schedule into ``<out>/<variant>``, then evaluated by
:func:`~skillgraph.demos.evaluation.evaluate` on the same unseen seeds. ``gmm_snap`` trains
nothing: it is the full checkpoint refined by the paper's rule (``snap`` to the nearest of the
mixture's means), since the preset's refinement is ``none``. A variant whose checkpoint is
already in ``<out>`` with the same switches is evaluated, not retrained, so an interrupted
table resumes and a longer one reuses the shorter one's runs. The table is also written to
``<out>/ablation.json`` after each variant.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

from skillgraph.errors import CheckpointError, UnknownNameError

#: name -> (the preset's model switches it changes, what it removes). Training always uses the
#: ``grounded`` preset otherwise.
VARIANTS: dict[str, tuple[dict, str]] = {
    "full": ({}, "every component (the grounded preset)"),
    "rope": ({"use_rope": False}, "no 2D RoPE on the keys (eq:rope)"),
    "smb": ({"use_smb": False}, "no Spatial Mixing Block (ADM, RoPE, WKV)"),
    "cmb": ({"use_cmb": False}, "no Channel Mixing Block (eq:channel)"),
    "gsm": ({"use_gsm": False}, "no Guided Self-attention (branches merged by a 1x1 conv)"),
    "sdfe": ({"use_spiking_branch": False}, "no Spiking Dense Feature Extraction"),
    "gmm_snap": ({}, "the full checkpoint refined by the paper's GMM snap rule"),
    "prior": ({"centroid_prior": False}, "no centroid prior (ours, not the paper's)"),
}


class AblationRow(NamedTuple):
    variant: str
    what: str
    object: str
    val_rmse_rad: float
    acc_s: float
    acc_t: float
    acc: float
    executed: int
    scored: int
    checkpoint: str


def _trained(folder: Path, changes: dict) -> bool:
    """Whether ``folder`` holds a finished checkpoint with ``changes`` applied."""
    cfg = folder / "config.json"
    if not cfg.is_file():
        return False
    try:
        model = json.loads(cfg.read_text())["model"]
    except (ValueError, KeyError) as e:
        raise CheckpointError(f"{cfg}: not a checkpoint config ({e}); delete {folder} to "
                              "retrain it") from None
    from skillgraph.demos.training import preset

    want = preset("grounded", **changes)[0].model_dump(mode="json")
    differ = [k for k, v in want.items() if k != "output_dim" and model.get(k, v) != v]
    if differ:
        raise CheckpointError(f"{folder} was trained with other settings ({', '.join(differ)}); "
                              "delete it or pick another --out")
    return True


def ablate(skill: str, robot: str, out: str | Path, variants: list[str] | None = None,
           trials: int = 20, objects: list[str] | None = None, demos: int = 40,
           epochs: int = 150, data: str | Path | None = None, first_seed: int = 100_000,
           progress: bool = True,
           on_row: Callable[[AblationRow], None] | None = None) -> list[AblationRow]:
    """Train (or reuse) and evaluate every variant; return one row per variant and object."""
    from skillgraph.demos.evaluation import evaluate
    from skillgraph.demos.training import preset, train_skill
    from skillgraph.policy import load_checkpoint

    names = list(variants or VARIANTS)
    for n in names:
        if n not in VARIANTS:
            raise UnknownNameError("ablation variant", n, tuple(VARIANTS))
    out = Path(out)
    rows: list[AblationRow] = []
    for name in names:
        changes, what = VARIANTS[name]
        folder = out / ("full" if name == "gmm_snap" else name)
        if not _trained(folder, changes):
            train_skill(skill, robot, data, folder, demos, epochs, overwrite=True,
                        config=preset("grounded", **changes)[0], progress=progress)
        rmse = float(load_checkpoint(folder).meta.metrics.get("val_rmse_rad", math.nan))
        res = evaluate(skill, robot, trials, objects, "snap" if name == "gmm_snap" else None,
                       folder, first_seed)
        for r in res.rows:
            row = AblationRow(name, what, r.object, rmse, r.acc_s, r.acc_t, r.acc, r.executed,
                              r.scored, str(folder))
            rows.append(row)
            if on_row is not None:
                on_row(row)
        _write_table(out / "ablation.json", skill, robot, trials, first_seed, rows)
    return rows


def _write_table(path: Path, skill: str, robot: str, trials: int, first_seed: int,
                 rows: list[AblationRow]) -> None:
    """Write the rows so far atomically (after every variant: an interrupted run keeps them)."""
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"skill": skill, "robot": robot, "trials": trials,
                               "first_seed": first_seed,
                               "rows": [r._asdict() for r in rows]}, indent=1))
    tmp.replace(path)
