"""The ``collect``, ``train`` and ``eval`` commands (registered on the ``skillgraph`` app).

Thin drivers over :func:`~skillgraph.demos.collecting.collect`,
:func:`~skillgraph.demos.training.train_skill` and :func:`~skillgraph.demos.evaluation.evaluate`:
options in, a rich progress bar on stderr while they run, a table (or ``--json``) out.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

out = Console()
err = Console(stderr=True)

SkillArg = Annotated[str, typer.Argument(help="A registered skill, e.g. side_grasp.")]
RobotOpt = Annotated[str, typer.Option(help="A registered robot or a path to profile.toml.")]
ObjectsOpt = Annotated[list[str] | None, typer.Option(
    "--objects", help="Objects (repeat, or comma-separated); default: the paper's for the skill.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")]


def _objects(raw: list[str] | None) -> list[str] | None:
    names = [o.strip() for r in raw or [] for o in r.split(",") if o.strip()]
    return names or None


def _print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2, default=str) + "\n")


def _bar(disable: bool):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), console=err, disable=disable)


def collect_cmd(
    skill: SkillArg,
    robot: RobotOpt = "humanoid",
    episodes: Annotated[int, typer.Option(help="Kept episodes the dataset should hold.")] = 40,
    objects: ObjectsOpt = None,
    out_dir: Annotated[Path | None, typer.Option(
        "--out", help="Dataset folder (default demos/ROBOT/SKILL).")] = None,
    first_seed: Annotated[int, typer.Option(help="Seeds run from here up.")] = 0,
    max_seeds: Annotated[int | None, typer.Option(
        help="New seeds to try at most (default 3 x episodes + 10).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Record scripted-expert demonstrations of a skill on seeded scenes (resumable)."""
    from skillgraph.demos.collecting import collect

    with _bar(as_json) as bar:
        task = bar.add_task(f"collect {skill}", total=None)
        counts = {"ok": 0, "failed": 0}

        def tick(rec) -> None:
            counts[rec.status] += 1
            bar.update(task, advance=1, description=(
                f"collect {skill}: seed {rec.seed} {rec.object} {rec.status}"
                f"  ({counts['ok']} kept, {counts['failed']} failed)"))

        res = collect(skill, robot, episodes, _objects(objects), out_dir, first_seed,
                      progress=tick, max_seeds=max_seeds)
    card = res.card
    if as_json:
        _print_json({"path": str(res.path), "new_ok": res.new_ok, "new_failed": res.new_failed,
                     "skipped": res.skipped, "complete": res.complete,
                     "card": card.model_dump(mode="json")})
        return
    t = Table(title=f"{skill} demonstrations on {card.robot} in {res.path}")
    for col in ("object", "kept", "failed"):
        t.add_column(col)
    for o, c in card.per_object.items():
        t.add_row(o, str(c.ok), str(c.failed))
    out.print(t)
    out.print(f"this run: {res.new_ok} kept, {res.new_failed} failed, {res.skipped} seeds "
              f"already done; dataset: {card.episodes} episodes, {card.failures} failed seeds")
    for reason, n in list(card.failure_reasons.items())[:3]:
        out.print(f"  failure x{n}: {reason}", markup=False, highlight=False)
    if not res.complete:
        err.print(f"[yellow]only {card.episodes} of {episodes} episodes: the seed budget ran "
                  "out; run again (it continues) or raise --max-seeds[/]")


def train_cmd(
    skill: SkillArg,
    robot: RobotOpt = "humanoid",
    demos: Annotated[int | None, typer.Option(
        help="Use the first N episodes (default all).")] = None,
    data: Annotated[Path | None, typer.Option(
        help="Dataset folder (default demos/ROBOT/SKILL).")] = None,
    out_dir: Annotated[Path | None, typer.Option(
        "--out", help="Checkpoint folder (default checkpoints/ROBOT/SKILL).")] = None,
    epochs: Annotated[int, typer.Option(help="Epochs (early stopping may end sooner).")] = 300,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted run.")] = False,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="Replace an existing checkpoint.")] = False,
    input: Annotated[str, typer.Option(
        "--input", help="grounded: RGB + the box of the skill's object as the rule-based "
        "planner grounds it (default); rgb: the paper's RGB-only model.")] = "grounded",
    targets: Annotated[str, typer.Option(
        "--targets", help="mirrored: the moving arm's joints, the other arm's episodes "
        "mirrored into one arm (a mirror-symmetric robot); arms: every arm's joints, the "
        "moving arm's fitted; auto (default): mirrored where the robot allows it.")] = "auto",
    centroid_degree: Annotated[int | None, typer.Option(
        "--centroid-degree", min=1, max=3, help="With the grounded input: monomials of the "
        "target's centroid up to this degree beside the head's features (default: the "
        "preset's, 2).")] = None,
    centroid_prior: Annotated[bool | None, typer.Option(
        "--centroid-prior/--no-centroid-prior", help="With the grounded input: start from a "
        "frozen ridge fit of the joints on the target's centroid, the network learning the "
        "residual (default: the preset's).")] = None,
    centroid_anchor: Annotated[str | None, typer.Option(
        "--centroid-anchor", help="With the grounded input: mean (the target's centroid) or "
        "base (the bottom of its region, where it stands: the same for objects of any "
        "height) as the point the centroid features place (default: the preset's, mean).")] = None,
    labels: Annotated[str, typer.Option(
        "--labels", help="nominal: the demonstrator's clutter-free key pose (the run-time "
        "search turns it away from clutter); executed: the one it took; auto (default): "
        "nominal where every episode records it.")] = "auto",
    state: Annotated[bool | None, typer.Option(
        "--state/--no-state", help="Also give the network the arm's joints as they are when "
        "the skill starts (default: the skill's state_input: deliver and pour).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Train a skill's RASNet-GMM checkpoint on collected demonstrations."""
    import warnings

    from skillgraph.demos.training import preset, train_skill

    changes = {k: v for k, v in (("centroid_degree", centroid_degree),
                                 ("centroid_prior", centroid_prior),
                                 ("centroid_anchor", centroid_anchor)) if v is not None}
    config = None
    if changes:
        from pydantic import ValidationError

        try:
            config = preset(input, **changes)[0]
        except ValidationError as e:
            msg = e.errors()[0]["msg"].removeprefix("Value error, ")
            raise typer.BadParameter(f"{msg} (with --input {input})") from None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res, d = train_skill(skill, robot, data, out_dir, demos, epochs, resume, overwrite,
                             config=config, progress=not as_json, input=input,
                             targets=targets, labels=labels, state=state)
    for w in caught:
        err.print(f"[yellow]warning: {w.message}[/]", highlight=False)
    m = res.policy.meta.metrics
    summary = {"checkpoint": str(res.checkpoint), "demos": len(d.dataset), "data": str(d.root),
               "joints": d.joint_names, "labels": d.labels,
               "state_input": res.policy.meta.model.state_input, "epochs_run": res.epochs_run,
               "best_epoch": res.best_epoch,
               "best_val_loss": res.best_val_loss, "stopped_early": res.stopped_early,
               "val_rmse_rad": m.get("val_rmse_rad"), "seconds": res.seconds,
               "dataset_hash": res.policy.meta.dataset.hash}
    if as_json:
        _print_json(summary)
        return
    out.print(f"checkpoint {res.checkpoint}: {len(d.dataset)} demos ({d.labels} key poses), "
              f"{res.epochs_run} epochs "
              f"(best {res.best_epoch}, val loss {res.best_val_loss:.4f}, a_in RMSE "
              f"{m.get('val_rmse_rad', float('nan')):.3f} rad), {res.seconds:.0f} s")


def _rate(rate: float, hits: int, n: int) -> str:
    return f"{rate:.2f} ({hits}/{n})" if n else "- (0/0)"


def eval_cmd(
    skill: SkillArg,
    robot: RobotOpt = "humanoid",
    trials: Annotated[int, typer.Option(help="Seeded trials per object.")] = 20,
    objects: ObjectsOpt = None,
    gmm: Annotated[str | None, typer.Option(
        help="GMM refinement: snap, none, gate or blend (default: the checkpoint's).")] = None,
    checkpoint: Annotated[Path | None, typer.Option(
        help="Checkpoint folder (default: the rasnet policy's lookup).")] = None,
    first_seed: Annotated[int, typer.Option(
        help="Evaluation seeds start here; none may be a training seed.")] = 100_000,
    planner: Annotated[str, typer.Option(
        help="The planner whose skill choice Acc_s scores.")] = "rule_based",
    policy: Annotated[str, typer.Option(
        help="rasnet (the checkpoint) or expert (the scripted demonstrator, for reference).")
    ] = "rasnet",
    search: Annotated[str, typer.Option(
        "--search", help="yaw (default): when the check refuses a grasp's or a delivery's "
        "proposal, turn it about the vertical through the predicted grasp point in 15 deg "
        "steps; none: the proposal or nothing.")
    ] = "yaw",
    project: Annotated[str, typer.Option(
        "--project", help="axis (default): a side grasp's proposal is levelled, set to the "
        "skill's grasp height and its grasp point put on the object's axis, as the camera "
        "measures them, before the check, a grasp from above moved over the measured axis "
        "and a pinch put on the object's measured top face; level: a side grasp levelled, "
        "the network's grasp point kept; none: the network's output as it is (the paper's).")
    ] = "axis",
    as_json: JsonOpt = False,
) -> None:
    """Acc_s, Acc_t and Acc = Acc_s x Acc_t of a learned skill on unseen seeded scenes."""
    from skillgraph.demos.cases import cases_for
    from skillgraph.demos.evaluation import evaluate

    objs = _objects(objects)
    total = trials * len(cases_for(skill, objs)) if trials > 0 else None
    with _bar(as_json) as bar:
        task = bar.add_task(f"eval {skill}", total=total)

        def tick(t) -> None:
            bar.update(task, advance=1, description=(
                f"eval {skill}: {t.object} seed {t.seed} "
                f"{'skipped' if t.skipped else 'ok' if t.executed else 'failed'}"))

        res = evaluate(skill, robot, trials, objs, gmm, checkpoint, first_seed, planner,
                       policy, progress=tick, search=search, project=project)
    if as_json:
        _print_json(res.to_dict())
        return
    who = ("scripted expert" if res.checkpoint is None
           else f"rasnet ({res.gmm}, search {search}, project {project}) from {res.checkpoint}")
    t = Table(title=f"{skill} on {res.robot}, {who}, seeds {res.seeds[0]}..{res.seeds[-1]}")
    for col in ("object", "Acc_s", "Acc_t", "Acc", "skipped", "most common failure"):
        t.add_column(col)
    for r in res.rows:
        t.add_row(r.object, _rate(r.acc_s, r.selected, r.trials),
                  _rate(r.acc_t, r.executed, r.scored), "-" if r.acc != r.acc else f"{r.acc:.2f}",
                  str(r.skipped), r.top_failure)
    out.print(t)


def ablate_cmd(
    skill: SkillArg,
    robot: RobotOpt = "humanoid",
    variant: Annotated[list[str] | None, typer.Option(
        "--variant", help="full, rope, smb, cmb, gsm, sdfe, gmm_snap, prior (repeat, or "
        "comma-separated); default: all.")] = None,
    trials: Annotated[int, typer.Option(help="Seeded evaluation trials per object.")] = 20,
    objects: ObjectsOpt = None,
    demos: Annotated[int, typer.Option(help="Training episodes (the first N by seed).")] = 40,
    epochs: Annotated[int, typer.Option(help="Epochs (early stopping may end sooner).")] = 150,
    data: Annotated[Path | None, typer.Option(
        help="Dataset folder (default demos/ROBOT/SKILL).")] = None,
    out_dir: Annotated[Path | None, typer.Option(
        "--out", help="Where the variants' checkpoints go (default ablations/ROBOT/SKILL); "
        "finished ones are reused.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Each RASNet component off in turn: train, evaluate on the same unseen seeds, tabulate."""
    import warnings

    from skillgraph.demos.ablation import ablate
    from skillgraph.registry import load_robot

    name = load_robot(robot).name
    folder = out_dir or Path("ablations") / name / skill

    def tick(r) -> None:
        if not as_json:
            err.print(f"{r.variant} / {r.object}: Acc_t {r.acc_t:.2f} ({r.executed}/{r.scored})",
                      highlight=False)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = ablate(skill, robot, folder, _objects(variant), trials, _objects(objects), demos,
                      epochs, data, progress=not as_json, on_row=tick)
    if as_json:
        _print_json([r._asdict() for r in rows])
        return
    t = Table(title=f"{skill} on {name}: ablations, {trials} unseen seeds per object from 100000 "
              f"({folder})")
    for col in ("variant", "removes", "object", "val RMSE rad", "Acc_s", "Acc_t", "Acc"):
        t.add_column(col)
    for r in rows:
        t.add_row(r.variant, r.what, r.object, f"{r.val_rmse_rad:.3f}", f"{r.acc_s:.2f}",
                  _rate(r.acc_t, r.executed, r.scored), "-" if r.acc != r.acc else f"{r.acc:.2f}")
    out.print(t)
