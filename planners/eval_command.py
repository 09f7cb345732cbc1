"""``skillgraph eval-planner``: the planner evaluation as a command (its twin: evaluation.evaluate)."""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from skillgraph import SkillGraphError


def eval_planner_cmd(
    split: Annotated[
        str, typer.Option(help="train (seeds 0..) or heldout (seeds 1000000..).")
    ] = "heldout",
    scenes: Annotated[int, typer.Option(help="How many seeded scenes of the split.")] = 300,
    planner: Annotated[
        str, typer.Option(help="A registered planner: rule_based or vlm.")
    ] = "rule_based",
    ablation: Annotated[
        str, typer.Option(help="none, or semantic: the skill from the name, no geometry.")
    ] = "none",
    robot: Annotated[
        str, typer.Option(help="A registered robot or a path to profile.toml.")
    ] = "humanoid",
    as_json: Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")] = False,
) -> None:
    """Localisation, mask mIoU, Acc_s per class and latency of an LGSS planner on labelled scenes."""
    from skillgraph_planners.evaluation import evaluate

    if split not in ("train", "heldout"):
        raise SkillGraphError(f"--split must be train or heldout, got {split!r}")
    if ablation not in ("none", "semantic"):
        raise SkillGraphError(f"--ablation must be none or semantic, got {ablation!r}")
    if scenes < 1:
        raise SkillGraphError(f"--scenes must be at least 1, got {scenes}")
    err = Console(stderr=True)
    with Progress(console=err, transient=True, disable=as_json) as bar:
        task = bar.add_task(f"{planner} on {split}", total=scenes)
        report = evaluate(
            planner, split, scenes, ablation, robot, progress=lambda n: bar.advance(task, n)
        )
    if as_json:
        sys.stdout.write(json.dumps(report.model_dump(exclude={"results"}), indent=2) + "\n")
        return
    out = Console()
    title = (
        f"{planner}{' (semantic only)' if ablation == 'semantic' else ''} on {split} scenes "
        f"{report.seeds[0]}..{report.seeds[1]} ({report.scenes} scenes)"
    )
    t = Table(title=title)
    for col in ("class", "targets", "localised (IoU>=0.5)", "mask mIoU", "Acc_s"):
        t.add_column(col, justify="right" if col != "class" else "left")
    for r in [*report.rows, report.overall]:
        t.add_row(
            r.cls,
            str(r.targets),
            f"{r.localised:.1%}",
            f"{r.miou:.3f}",
            f"{r.acc_s:.1%}",
            style="bold" if r.cls == "overall" else None,
        )
    out.print(t)
    lat = Table(title="latency per stage (median ms per request)")
    lat.add_column("stage")
    lat.add_column("ms", justify="right")
    for k, v in report.latency_ms.items():
        lat.add_row(k, f"{v:.2f}")
    out.print(lat)
