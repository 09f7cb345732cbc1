"""Evaluate a learned skill as the paper does: Acc_s, Acc_t and Acc = Acc_s x Acc_t (eq. 12).

For each object and each seed (scenes the checkpoint never saw: seeds from ``first_seed``, which
must not overlap the training seeds recorded in the checkpoint), one trial:

* **Acc_s** (skill selection): the planner (rule-based by default) reads the scene's rendered
  head-camera frame and the request (``I want <object>``, or ``Pour water into the cup``); it
  counts when the skills it chooses for the object start with the chain the case runs in this
  scene (:func:`scene_chain`: ``side_grasp`` for the fanta, the grasp it picks; ``side_grasp,
  deliver`` for a delivery, or ``side_grasp, place, side_grasp, deliver`` where the object is on
  the other side from the recipient and is passed over to the other hand, as the planner does).
* **Acc_t** (execution): the case's chain runs on the scene, the skill under test with the
  ``rasnet`` policy proposing its key pose from the frame (the motion still checks and smooths
  it), the prerequisites before it with the scripted expert; it counts when the executor
  verifies the skill's effects. Trials whose prerequisites failed are not scored.

A scene where the chain's preconditions do not hold (the object's side is blocked, say) does
not test the skill at all; such trials are skipped and counted, in neither rate. A row's Acc is
the product of its two rates.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

from skillgraph.bench import Case
from skillgraph.demos.cases import cases_for
from skillgraph.policy.errors import DatasetError

EVAL_FIRST_SEED = 100_000


class TrialResult(NamedTuple):
    object: str
    seed: int
    skipped: bool  # the chain's preconditions do not hold in this scene; not scored
    planned: list[str]  # the planner's skills for the object, in order
    selected: bool  # counts toward Acc_s
    prereq_ok: bool  # the chain's earlier skills succeeded (the trial is scored for Acc_t)
    executed: bool  # counts toward Acc_t
    reason: str  # why execution failed ("" when it succeeded)
    plan_reason: str  # why selection failed ("" when it succeeded)
    wall_s: float


class Row(NamedTuple):
    object: str
    trials: int  # scored for Acc_s (not skipped)
    skipped: int
    selected: int
    scored: int
    executed: int
    acc_s: float
    acc_t: float
    acc: float
    top_failure: str


class EvalResult(NamedTuple):
    skill: str
    robot: str
    checkpoint: Path | None  # None for the scripted expert
    seeds: list[int]
    gmm: str
    rows: list[Row]
    trials: list[TrialResult]

    def to_dict(self) -> dict:
        return {"skill": self.skill, "robot": self.robot,
                "checkpoint": None if self.checkpoint is None else str(self.checkpoint),
                "seeds": [self.seeds[0], self.seeds[-1]] if self.seeds else [], "gmm": self.gmm,
                "rows": [{k: None if isinstance(v, float) and math.isnan(v) else v
                          for k, v in r._asdict().items()} for r in self.rows],
                "trials": [t._asdict() for t in self.trials]}


class _Route:
    """The learned policy for the skill under test, the expert for the skills before it."""

    def __init__(self, skill: str, learned, expert):
        self.skill, self.learned, self.expert = skill, learned, expert
        self.name = learned.name

    def key_pose(self, skill, params, world, check):
        chosen = self.learned if skill.name == self.skill else self.expert
        return chosen.key_pose(skill, params, world, check)


def check_seeds(seeds: range, meta, checkpoint: Path) -> None:
    """Refuse evaluation seeds the checkpoint was trained on (or whose training seeds are unknown).

    Raises:
        DatasetError: naming the overlap and a first seed that avoids it.

    """
    trained = None if meta.dataset is None else meta.dataset.seeds
    if trained is None:
        raise DatasetError(f"{checkpoint} does not record its training seeds, so unseen scenes "
                           "cannot be guaranteed; retrain it with `skillgraph train`")
    overlap = sorted(set(seeds) & set(trained))
    if overlap:
        raise DatasetError(
            f"evaluation seeds {seeds.start}..{seeds.stop - 1} overlap {len(overlap)} of the "
            f"{len(trained)} training seeds of {checkpoint} (first: {overlap[0]}); pass "
            f"--first-seed {max(trained) + 1} or higher")


def instruction_for(case: Case) -> str:
    if "pour" in case.chain:
        return "Pour water into the cup"
    return "Shake my hand" if "handshake" in case.chain else f"I want {case.obj}"


def scene_chain(graph) -> list[str]:
    """List the skills the case's graph runs in this scene, in order (``bench.case_graph``).

    The case's chain, with the pass to the other hand where the recipient is on the other side.
    """
    return [graph.node(n).skill for n in graph.order()]


def _selection(case: Case, world, profile, planner) -> tuple[list[str], str]:
    """Return the planner's skills for the case's object on the frame, or why it failed."""
    from skillgraph.errors import SkillGraphError
    from skillgraph.planning import PlanningContext
    from skillgraph.predicates import HandEmpty, State

    state = State(p for p in world.state() if isinstance(p, HandEmpty))
    try:
        plan = planner.plan(instruction_for(case), world.observe(),
                            PlanningContext(robot=profile, state=state))
    except SkillGraphError as e:
        return [], str(e)
    g = plan.graph
    return [g.node(n).skill for n in g.order() if g.node(n).params.get("obj") == case.obj], ""


def run_eval_trial(case: Case, seed: int, profile, policy, planner) -> TrialResult:
    """One seeded trial: the planner's choice on the first frame, then the chain executed."""
    from skillgraph.bench import case_graph, case_world, execute_case
    from skillgraph.errors import GraphValidationError
    from skillgraph.registry import skills
    from skillgraph.runtime import Executor, ExecutorConfig

    t0 = time.perf_counter()
    world = case_world(case, profile, seed, policy)
    try:
        graph = case_graph(case, world)
        try:
            graph.validate(world.state(), skills, profile)
        except GraphValidationError as e:
            return TrialResult(case.obj, seed, True, [], False, False, False, str(e), "",
                               time.perf_counter() - t0)
        planned, plan_reason = _selection(case, world, profile, planner)
        chain = scene_chain(graph)
        selected = planned[:len(chain)] == chain
        if not selected and not plan_reason:
            plan_reason = f"planned {', '.join(planned) or 'nothing'} for the {case.obj}"
        try:
            report = execute_case(case, world, Executor(
                ExecutorConfig(max_attempts=1, max_replans=0), robot=profile), graph)
            pre = all(n.status == "success" for n in report.nodes[:-1])
            ok = report.nodes[-1].status == "success"
            reason = "" if ok else report.nodes[-1].reason or report.reason
        except Exception as e:  # a crash is a failed trial, with its reason (as in the bench)
            pre, ok, reason = True, False, f"{type(e).__name__}: {e}"
        return TrialResult(case.obj, seed, False, planned, selected, pre, ok, reason,
                           plan_reason, time.perf_counter() - t0)
    finally:
        world.close()


def summarize(trials: list[TrialResult]) -> list[Row]:
    rows = []
    for obj in dict.fromkeys(t.object for t in trials):
        ts = [t for t in trials if t.object == obj and not t.skipped]
        skipped = sum(t.skipped for t in trials if t.object == obj)
        scored = [t for t in ts if t.prereq_ok]
        sel, ex = sum(t.selected for t in ts), sum(t.executed for t in scored)
        acc_s = sel / len(ts) if ts else float("nan")
        acc_t = ex / len(scored) if scored else float("nan")
        why = Counter(t.reason.split(";")[0][:120] for t in ts if not t.executed and t.reason)
        rows.append(Row(obj, len(ts), skipped, sel, len(scored), ex, acc_s, acc_t, acc_s * acc_t,
                        why.most_common(1)[0][0] if why else ""))
    return rows


def evaluate(skill: str, robot: str = "humanoid", trials: int = 20,
             objects: list[str] | None = None, gmm: str | None = None,
             checkpoint: str | Path | None = None, first_seed: int = EVAL_FIRST_SEED,
             planner: str = "rule_based", policy: str = "rasnet",
             progress: Callable[[TrialResult], None] | None = None,
             search: str = "yaw", project: str = "axis") -> EvalResult:
    """Evaluate ``skill``'s checkpoint on ``trials`` unseen seeds per object.

    Args:
        skill: a registered skill some bench case demonstrates.
        robot: a registered robot or a path to a profile.
        trials: seeded trials per object (seeds ``first_seed .. first_seed + trials - 1``).
        objects: default: :data:`~skillgraph.demos.cases.DEFAULT_OBJECTS`.
        gmm: the GMM refinement (``snap``, ``none``, ``gate``, ``blend``); default: the
            checkpoint's.
        checkpoint: the checkpoint folder (default: the ``rasnet`` policy's lookup).
        first_seed: the first evaluation seed; no seed may be a training seed.
        planner: the registered planner whose skill choice Acc_s scores.
        policy: ``rasnet`` (the checkpoint) or ``expert`` (the scripted expert on the same
            seeds: the demonstrator's own Acc_t, a reference; no checkpoint is read).
        progress: called with each trial's result.
        search: the ``rasnet`` policy's search when the check refuses a proposal
            (:class:`~skillgraph.policy.sim_policy.RASNetSimPolicy`): ``yaw`` or ``none``.
        project: the ``rasnet`` policy's projection of a side grasp's proposal onto the
            skill's constraints before the check: ``axis``, ``level`` or ``none`` (the
            paper's: the network's output as it is; ``RASNetSimPolicy.PROJECTIONS``).

    Raises:
        UnknownNameError: unknown skill, robot, planner, GMM mode or object.
        CheckpointError: no checkpoint, or one for another skill or robot.
        DatasetError: evaluation seeds overlap the training seeds.

    """
    from skillgraph.errors import SkillGraphError, UnknownNameError
    from skillgraph.policy.sim_policy import RASNetSimPolicy, find_checkpoint, load_for
    from skillgraph.registry import load_robot, planners, skills
    from skillgraph.sim.expert import ExpertPolicy

    modes = ("snap", "none", "gate", "blend")
    if gmm is not None and gmm not in modes:
        raise UnknownNameError("GMM mode", gmm, modes)
    if policy not in ("rasnet", "expert"):
        raise UnknownNameError("evaluation policy", policy, ("rasnet", "expert"))
    if trials < 1 or first_seed < 0:
        raise SkillGraphError(f"trials must be >= 1 and first_seed >= 0; got {trials}, "
                              f"{first_seed}")
    sk = skills.get(skill)
    cases = cases_for(skill, objects)
    profile = load_robot(robot)
    seeds = range(first_seed, first_seed + trials)
    path, mode = None, "expert"
    route = ExpertPolicy()
    if policy == "rasnet":
        path = Path(checkpoint) if checkpoint is not None else find_checkpoint(sk, profile.name)
        learned_policy = load_for(sk, path, profile.name)
        check_seeds(seeds, learned_policy.meta, path)
        learned = RASNetSimPolicy({skill: learned_policy}, gmm_mode=gmm, search=search,
                                  project=project)
        route = _Route(skill, learned, ExpertPolicy())
        mode = gmm or learned_policy.meta.model.gmm.mode
    plan_with = planners.get(planner)()
    results = []
    for case in cases:
        for seed in seeds:
            results.append(run_eval_trial(case, seed, profile, route, plan_with))
            if progress is not None:
                progress(results[-1])
    return EvalResult(skill, profile.name, path, list(seeds), mode, summarize(results), results)
