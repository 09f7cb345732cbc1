"""The ``skillgraph`` command: a thin driver over the library (every command has a Python twin).

Errors a user can meet end in one sentence on stderr and the error's own exit code, never a
traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table

from skillgraph import registry
from skillgraph.errors import SkillGraphError
from skillgraph.skill import type_name

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Language + one camera frame -> a checked graph of manipulation skills.")
robots_app = typer.Typer(no_args_is_help=False, invoke_without_command=True,
                         help="List robot profiles, or inspect one.")
app.add_typer(robots_app, name="robots")
out = Console()
err = Console(stderr=True)

JsonOpt = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")]


def _print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2, default=str) + "\n")


@app.command("skills")
def skills_cmd(as_json: JsonOpt = False) -> None:
    """List the registered skills."""
    rows = []
    for name in registry.skills.names():
        s = registry.skills.get(name)
        rows.append({
            "name": name, "motion": s.motion, "posture": s.posture, "checkpoint": s.checkpoint,
            "params": {k: type_name(f.annotation) for k, f in s.Params.model_fields.items()},
            "description": s.description, "origin": registry.skills.origin(name),
        })
    if as_json:
        _print_json({"skills": rows, "failed": registry.skills.failures})
        return
    t = Table(title="skills")
    for col in ("name", "params", "motion", "posture", "description"):
        t.add_column(col)
    for r in rows:
        t.add_row(r["name"], ", ".join(f"{k}: {v}" for k, v in r["params"].items()), r["motion"],
                  r["posture"] or "-", r["description"])
    out.print(t)
    for name, why in registry.skills.failures.items():
        err.print(f"[yellow]skipped skill plugin {name}: {why}[/]")


@app.command("planners")
def planners_cmd(as_json: JsonOpt = False) -> None:
    """List the registered planners."""
    rows = [{"name": n, "origin": registry.planners.origin(n),
             "description": (registry.planners.get(n).__doc__ or "").strip().splitlines()[0:1]}
            for n in registry.planners.names()]
    if as_json:
        _print_json({"planners": rows, "failed": registry.planners.failures})
        return
    t = Table(title="planners")
    t.add_column("name")
    t.add_column("description")
    for r in rows:
        t.add_row(r["name"], " ".join(r["description"]))
    out.print(t)


@robots_app.callback()
def robots_cmd(ctx: typer.Context, as_json: JsonOpt = False) -> None:
    """List the registered robot profiles."""
    if ctx.invoked_subcommand:
        return
    rows = []
    for n in registry.robots.names():
        p = registry.load_robot(n)
        rows.append({"name": n, "description": p.description, "arms": sorted(p.arms),
                     "cameras": sorted(p.cameras), "capabilities": p.capabilities,
                     "profile": str(registry.robots.get(n))})
    if as_json:
        _print_json({"robots": rows, "failed": registry.robots.failures})
        return
    t = Table(title="robots")
    for col in ("name", "arms", "cameras", "capabilities", "description"):
        t.add_column(col)
    for r in rows:
        t.add_row(r["name"], ", ".join(r["arms"]), ", ".join(r["cameras"]),
                  ", ".join(r["capabilities"]), r["description"])
    out.print(t)


@robots_app.command("show")
def robots_show(name: str, as_json: JsonOpt = False) -> None:
    """Print a validated robot profile (by name or path to profile.toml)."""
    p = registry.load_robot(name)
    data = p.model_dump(mode="json")
    if as_json:
        _print_json(data)
    else:
        out.print_json(data=data)


@robots_app.command("check")
def robots_check(
    name: Annotated[str, typer.Argument(help="A registered robot, or a path to profile.toml.")],
    png: Annotated[Optional[Path], typer.Option(help="Reachability map PNG (default: reach-NAME.png).")] = None,
    samples: Annotated[int, typer.Option(help="Random configurations for the FK comparison.")] = 50,
    grid_step: Annotated[float, typer.Option(help="Reachability grid step over the workspace (m).")] = 0.05,
    min_reach: Annotated[float, typer.Option(help="Share of cells each grasp skill must reach.")] = 0.5,
    reach: Annotated[bool, typer.Option("--reach/--no-reach", help="Compute the reachability map.")] = True,
    as_json: JsonOpt = False,
) -> None:
    """Load a profile's URDF in Pinocchio and PyBullet and check it; non-zero exit on a failure."""
    from rich.progress import Progress

    from skillgraph.profiles.check import ProfileCheckFailed, check_profile

    p = registry.load_robot(name)
    png = png or Path(f"reach-{p.name}.png")
    with Progress(console=err, transient=True, disable=as_json) as bar:
        def progress(total: int):
            task = bar.add_task("reachability map", total=total)
            return lambda: bar.advance(task)

        report = check_profile(p, samples=samples, reach=reach, step_m=grid_step,
                               min_reach=min_reach, png=png if reach else None, progress=progress)
    if as_json:
        _print_json({"robot": report.robot, "profile": report.source, "ok": report.ok,
                     "checks": [r._asdict() for r in report.results],
                     "png": str(report.png) if report.png else None})
    else:
        t = Table(title=f"robots check {report.robot} ({report.source})")
        for col in ("check", "result", "detail"):
            t.add_column(col)
        for r in report.results:
            t.add_row(r.name, "[green]pass[/]" if r.ok else "[bold red]FAIL[/]", r.detail)
        out.print(t)
        if report.png:
            out.print(f"reachability map: {report.png}")
    if not report.ok:
        raise ProfileCheckFailed(report)


@robots_app.command("new")
def robots_new(
    name: Annotated[str, typer.Argument(help="The new robot's name.")],
    urdf: Annotated[Path, typer.Option(help="The robot's URDF file.")],
    out_dir: Annotated[Optional[Path], typer.Option("--out", help="Folder for profile.toml (default: ./NAME).")] = None,
    ee: Annotated[Optional[str], typer.Option(help="End-effector frame (default: the best candidate).")] = None,
) -> None:
    """Scaffold a profile.toml from a URDF (never overwrites), to finish and then `robots check`."""
    from skillgraph.profiles.scaffold import scaffold

    path = scaffold(name, urdf, out_dir, ee)
    out.print(f"wrote {path}: finish the TODOs, then run skillgraph robots check {path}",
              markup=False, highlight=False)


def _dry_run(graph_file: Path, state_file: Optional[Path], as_json: bool, execute: bool) -> None:
    from skillgraph.graph import SkillGraph
    from skillgraph.predicates import State
    from skillgraph.render import tree
    from skillgraph.runtime import Executor
    from skillgraph.world import SymbolicWorld

    g = SkillGraph.load(graph_file)
    if state_file is not None:
        if not state_file.is_file():
            raise SkillGraphError(f"{state_file}: no such state file")
        state = State.from_json(json.loads(state_file.read_text()))
        assumed = False
    else:
        state, assumed = g.required_state(), True
    final = g.validate(state)
    result = {"graph": g.to_dict(), "initial_state": state.to_json(), "assumed_state": assumed,
              "final_state": final.to_json()}
    if execute:
        report = Executor().run(g, SymbolicWorld(state))
        result["report"] = report.model_dump()
    if as_json:
        _print_json(result)
        return
    out.print(tree(g), markup=False, highlight=False)
    out.print(("assumed " if assumed else "") + "initial state: " + ", ".join(map(str, state)))
    out.print("after the graph: " + ", ".join(map(str, final)))
    if execute:
        out.print(f"dry run: {result['report']['outcome']}")


SeedOpt = Annotated[int, typer.Option(help="Fixes the scene layout, and so the whole run.")]
RobotOpt = Annotated[str, typer.Option(help="A registered robot or a path to profile.toml.")]
SceneOpt = Annotated[str, typer.Option(help="Scene: bar, pour, bin or a scene.json file.")]
PickOpt = Annotated[Optional[str], typer.Option(help="Which object, when the request is ambiguous.")]
PlannerOpt = Annotated[str, typer.Option(help="A registered planner.")]


def _print_plan(plan) -> None:
    from skillgraph.render import tree

    out.print(f"[bold]plan[/] ({plan.planner}, confidence {plan.confidence:.2f}):")
    for i, t in enumerate(plan.trace, 1):
        out.print(f"  {i}. {t.step}: {t.detail}", markup=False, highlight=False)
    out.print(tree(plan.graph), markup=False, highlight=False)


@app.command("plan")
def plan_cmd(
    instruction: Annotated[str, typer.Argument(help='The request, e.g. "I want Fanta".')],
    graph: Annotated[Optional[Path], typer.Option(help="Plan from a graph JSON file instead of a planner.")] = None,
    state: Annotated[Optional[Path], typer.Option(help="Initial state for --graph, as JSON.")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Plan only; no motion (always true here).")] = True,
    robot: RobotOpt = "humanoid",
    scene: SceneOpt = "bar",
    seed: SeedOpt = 0,
    pick: PickOpt = None,
    planner: PlannerOpt = "rule_based",
    as_json: JsonOpt = False,
) -> None:
    """Plan a request from the robot's camera frame: graph + reasoning trace, validated, no motion."""
    if graph is not None:
        _dry_run(graph, state, as_json, execute=False)
        return
    from skillgraph.pipeline import RunOptions, plan_request

    plan, final = plan_request(RunOptions(instruction=instruction, robot=robot, scene=scene, seed=seed,
                                          pick=pick, planner=planner))
    if as_json:
        _print_json({**plan.to_dict(), "expected_state": final.to_json()})
        return
    _print_plan(plan)


@app.command("run")
def run_cmd(
    instruction: Annotated[str, typer.Argument(help='The request, e.g. "I want Fanta".')],
    robot: RobotOpt = "humanoid",
    scene: SceneOpt = "bar",
    seed: SeedOpt = 0,
    policy: Annotated[str, typer.Option(help="Who proposes key poses: expert (scripted) or rasnet.")] = "expert",
    planner: PlannerOpt = "rule_based",
    pick: PickOpt = None,
    gui: Annotated[bool, typer.Option("--gui", help="Open the PyBullet window.")] = False,
    record: Annotated[Optional[Path], typer.Option(help="Folder for frames, a GIF, plan and report.")] = None,
    graph: Annotated[Optional[Path], typer.Option(help="With --dry-run: run this graph JSON file.")] = None,
    state: Annotated[Optional[Path], typer.Option(help="With --dry-run: the initial state, as JSON.")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Execute --graph on a symbolic world.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Observe, plan, check, execute, verify and report, in simulation."""
    if dry_run:
        if graph is None:
            raise SkillGraphError("--dry-run runs a graph file on a symbolic world; pass --graph FILE")
        _dry_run(graph, state, as_json, execute=True)
        return
    from skillgraph.pipeline import RunOptions, run_request

    opts = RunOptions(instruction=instruction, robot=robot, scene=scene, seed=seed, policy=policy,
                      planner=planner, pick=pick, gui=gui, record=record)
    quiet = as_json
    events = None if quiet else (lambda s: out.print(f"  · {s}", markup=False, highlight=False))
    if not quiet:
        out.print(f"[bold]{instruction}[/] — robot {robot}, scene {scene}, seed {seed}, policy {policy}")
    result = run_request(opts, on_event=events, on_plan=None if quiet else _print_plan)
    if as_json:
        _print_json(result.to_dict())
        return
    rep = result.report
    t = Table(title=f"outcome: {rep.outcome}")
    for col in ("node", "ran", "status", "attempts", "seconds"):
        t.add_column(col)
    for n in rep.nodes:
        t.add_row(n.id, n.invocation, n.status, str(len(n.attempts)), f"{n.seconds:.1f}")
    out.print(t)
    out.print("stages: " + ", ".join(f"{k} {v:.2f} s" for k, v in rep.timings.items())
              + f"; simulated {rep.extra.get('sim_seconds', 0):.1f} s")
    if record:
        out.print(f"recorded to {record}/ (observation.png, frames/, run.gif, graph.png, plan.json, report.json)")


bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks that print tables.")
app.add_typer(bench_app, name="bench")


@bench_app.command("expert")
def bench_expert_cmd(
    trials: Annotated[int, typer.Option(help="Seeded trials per (skill, object).")] = 100,
    case: Annotated[Optional[list[str]], typer.Option(help="Only these cases (prefix match).")] = None,
    first_seed: Annotated[int, typer.Option(help="Seeds run from here.")] = 1000,
    workers: Annotated[int, typer.Option(help="Processes.")] = 2,
    robot: RobotOpt = "humanoid",
    as_json: JsonOpt = False,
) -> None:
    """Scripted-expert success per (skill, object) over seeded randomized scenes."""
    from rich.progress import Progress

    from skillgraph.bench import CASES, bench_expert, summarize

    cases = [c for c in CASES if not case or any(c.name.startswith(p) for p in case)]
    if not cases:
        raise SkillGraphError(f"no case matches {case}; cases: {', '.join(c.name for c in CASES)}")
    with Progress(console=err, transient=True, disable=as_json) as bar:
        task = bar.add_task("expert trials", total=len(cases) * trials)
        results = bench_expert(cases, trials, first_seed, workers, robot,
                               progress=lambda t: bar.advance(task))
    rows = summarize(results)
    if as_json:
        _print_json({"rows": rows, "trials": [t._asdict() for t in results]})
        return
    t = Table(title=f"scripted expert, {trials} seeded trials each (seeds {first_seed}..{first_seed + trials - 1})")
    for col in ("case", "success", "rate", "mean wall s", "most common failure"):
        t.add_column(col)
    for r in rows:
        t.add_row(r["case"], f"{r['success']}/{r['scored']}", f"{r['rate']:.1%}", f"{r['wall_s']:.1f}",
                  r["top_failure"])
    out.print(t)


@bench_app.command("requests")
def bench_requests_cmd(
    request: Annotated[Optional[list[str]], typer.Option(help="Requests (default: the four of the README).")] = None,
    seeds: Annotated[int, typer.Option(help="Seeds 0..N-1 per request.")] = 20,
    workers: Annotated[int, typer.Option(help="Processes.")] = 2,
    robot: RobotOpt = "humanoid",
    scene: SceneOpt = "bar",
    as_json: JsonOpt = False,
) -> None:
    """Whole runs (plan from the pixels, execute with the expert) per request over seeds."""
    from rich.progress import Progress

    from skillgraph.bench import REQUESTS, bench_requests
    from skillgraph.sim.scene import scene_spec

    scene_spec(scene)  # an unknown scene fails here, once, not in every run
    reqs = list(request or REQUESTS)
    with Progress(console=err, transient=True, disable=as_json) as bar:
        task = bar.add_task("runs", total=len(reqs) * seeds)
        runs = bench_requests(reqs, range(seeds), workers, robot, progress=lambda r: bar.advance(task),
                              scene=scene)
    if as_json:
        _print_json([r._asdict() for r in runs])
        return
    t = Table(title=f"skillgraph run, scene {scene}, seeds 0..{seeds - 1}")
    for col in ("request", "success", "mean wall s", "failed seeds: reason"):
        t.add_column(col)
    for q in reqs:
        rs = [r for r in runs if r.request == q]
        bad = [f"{r.seed}: {r.reason[:70]}" for r in rs if not r.ok]
        t.add_row(q, f"{sum(r.ok for r in rs)}/{len(rs)}",
                  f"{sum(r.wall_s for r in rs) / len(rs):.1f}", "\n".join(bad[:4]) + (" ..." if len(bad) > 4 else ""))
    out.print(t)


@bench_app.command("speed")
def bench_speed_cmd(
    repeats: Annotated[int, typer.Option(help="Repeats per timing (median).")] = 5,
    runs: Annotated[int, typer.Option(help="Whole seeded runs of 'I want Fanta' to time.")] = 3,
    robot: RobotOpt = "humanoid",
    as_json: JsonOpt = False,
) -> None:
    """Per-stage timings, each beside a baseline measured in the same process."""
    from skillgraph.bench import bench_run, bench_speed

    rows = bench_speed(repeats, robot) + [bench_run("I want Fanta", range(runs), robot)]
    if as_json:
        _print_json(rows)
        return
    t = Table(title="speed (median)")
    for col in ("stage", "seconds", "baseline", "baseline s", "ratio", "note"):
        t.add_column(col)
    for r in rows:
        t.add_row(r["stage"], f"{r['seconds']:.4g}", r["baseline"], f"{r['baseline_s']:.4g}",
                  f"{r['seconds'] / r['baseline_s']:.2f}x", r.get("note", ""))
    out.print(t)


@bench_app.command("policy")
def bench_policy_cmd(
    calls: Annotated[int, typer.Option(help="Timed batch-1 predictions per row.")] = 200,
    repeats: Annotated[int, typer.Option(help="WKV repeats (minimum shown).")] = 5,
    checkpoint: Annotated[Optional[Path], typer.Option(
        help="A RASNet checkpoint (default: the humanoid's side_grasp).")] = None,
    frame: Annotated[str, typer.Option(
        help="sim: a rendered bar-scene frame, target grounded; random: noise, fixed box.")] = "sim",
    threads: Annotated[Optional[int], typer.Option(
        help="torch threads (default: torch's; the policy's predictions run at 1).")] = None,
    model: Annotated[bool, typer.Option("--model", help="Also time the model and ablations.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """RASNet-GMM batch-1 inference (Hz) beside a ResNet-18, and the fast WKV against its loop."""
    import torch

    from skillgraph.policy import benchmark

    if threads:
        torch.set_num_threads(threads)
    if as_json:
        _print_json(benchmark.collect(repeats=repeats, calls=calls, checkpoint=checkpoint,
                                      frame=frame, threads=threads))
        return
    sections = ("inference", "wkv") + (("model",) if model else ())
    benchmark.report(out, sections=sections, repeats=repeats, calls=calls, checkpoint=checkpoint,
                     frame=frame, threads=threads)


# Demonstrations -> training -> evaluation of a learned skill (skillgraph/demos/commands.py).
from skillgraph.demos import commands as _demos  # noqa: E402

app.command("collect")(_demos.collect_cmd)
app.command("train")(_demos.train_cmd)
app.command("eval")(_demos.eval_cmd)
app.command("ablate")(_demos.ablate_cmd)

# LGSS planners on the labelled scene set (planners/eval_command.py; logic in planners/evaluation.py).
from skillgraph_planners.eval_command import eval_planner_cmd  # noqa: E402

app.command("eval-planner")(eval_planner_cmd)


def main() -> None:
    try:
        app(standalone_mode=False)
    except SkillGraphError as e:
        err.print(f"[bold red]error:[/] {e}", highlight=False, soft_wrap=True)
        sys.exit(e.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err.print("aborted")
        sys.exit(130)
    except typer.Exit as e:
        sys.exit(e.exit_code)
    except typer.TyperException as e:  # usage errors: unknown command, bad option
        if hasattr(e, "show"):
            e.show()
        sys.exit(getattr(e, "exit_code", 2))


if __name__ == "__main__":
    main()
