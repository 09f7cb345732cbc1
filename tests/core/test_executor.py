"""Executor behaviour, written as tables of what each node should do."""

import pytest

import skillgraph as sg
from skillgraph.planning import Plan, PlanningContext


def _statuses(report):
    return [(n.id, n.invocation, n.status, [a.status for a in n.attempts]) for n in report.nodes]


def test_runs_in_order_and_verifies(fanta_graph, fanta_state):
    report = sg.Executor().run(fanta_graph, sg.SymbolicWorld(fanta_state))
    assert report.ok
    assert _statuses(report) == [
        ("n0", "side_grasp(obj=fanta)", "success", ["success"]),
        ("n1", "deliver(obj=fanta, to=hand)", "success", ["success"]),
    ]
    assert "Delivered(fanta, hand)" in report.final_state


def test_retry_then_success(fanta_graph, fanta_state):
    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 1})
    report = sg.Executor().run(fanta_graph, world)
    assert report.ok
    assert _statuses(report)[0] == ("n0", "side_grasp(obj=fanta)", "success", ["failure", "success"])


def test_alternative_after_retries(fanta_graph, fanta_state):
    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 2})
    report = sg.Executor(sg.ExecutorConfig(max_attempts=2)).run(fanta_graph, world)
    assert _statuses(report)[0] == ("n0", "lift_up(obj=fanta)", "success", ["failure", "failure", "success"])


def test_refused_when_a_precondition_is_false_live(fanta_graph, fanta_state):
    """The first attempt fails and knocks the can over: side grasp is then refused, lift up runs."""
    def knock_over(world, skill):
        world.facts = world.facts.apply([], [sg.Upright("fanta")])

    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 1}, on_fail=knock_over)
    report = sg.Executor().run(fanta_graph, world)
    n0 = report.nodes[0]
    assert [a.status for a in n0.attempts] == ["failure", "refused", "success"]
    assert "precondition Upright(fanta) is false" in n0.attempts[1].reason
    assert n0.invocation == "lift_up(obj=fanta)"


class _Replanner(sg.Planner):
    """Re-plans from the current state: lift up instead of the failed side grasp."""

    name = "replanner"

    def __init__(self):
        self.contexts = []

    def plan(self, instruction, observation, context: PlanningContext) -> Plan:
        self.contexts.append(context)
        g = sg.SkillGraph()
        a = g.add("lift_up", {"obj": "fanta"})
        g.add("deliver", {"obj": "fanta"}, after=a)
        return Plan(graph=g, planner=self.name)


def test_recovery_replans_at_the_failed_node(fanta_state):
    g = sg.SkillGraph()
    g.add("side_grasp", {"obj": "fanta"}, id="grasp")
    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 5})
    planner = _Replanner()
    report = sg.Executor().run(g, world, planner=planner, instruction="I want Fanta")
    assert report.ok and report.replans == 1
    assert _statuses(report) == [
        ("grasp", "side_grasp(obj=fanta)", "failure", ["failure", "failure"]),
        ("n0", "lift_up(obj=fanta)", "success", ["success"]),
        ("n1", "deliver(obj=fanta)", "success", ["success"]),
    ]
    ctx = planner.contexts[0]
    assert ctx.failed[0].node == "grasp" and "failed (scripted)" in ctx.failed[0].reason
    assert sg.OnTable("fanta") in ctx.state  # the planner saw the live state, not the plan's


def test_the_world_recovers_before_the_re_plan_looks(fanta_state):
    """A failed node can leave an arm between the camera and the table: the world is asked to
    recover (the simulation brings empty arms home) before it is observed again."""
    calls = []

    class Recovering(sg.SymbolicWorld):
        def recover(self):
            calls.append("recover")
            return ["the empty right arm went home"]

        def observe(self):
            calls.append("observe")
            return super().observe()

    g = sg.SkillGraph()
    g.add("side_grasp", {"obj": "fanta"}, id="grasp")
    events = []
    report = sg.Executor(on_event=events.append).run(
        g, Recovering(fanta_state, failures={"side_grasp": 5}), planner=_Replanner())
    assert report.ok and report.replans == 1
    assert calls == ["recover", "observe"]
    assert "the empty right arm went home" in events


def test_the_re_plan_hears_of_every_way_the_node_failed(fanta_graph, fanta_state):
    """The side grasp fails twice and its alternative, lift up, twice more: the planner is told
    of both, each with its reason, so it does not choose the alternative again."""
    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 5, "lift_up": 5})
    planner = _Replanner()
    sg.Executor(sg.ExecutorConfig(max_replans=1)).run(fanta_graph, world, planner=planner)
    failed = planner.contexts[0].failed
    assert [(f.node, str(f.invocation)) for f in failed] == [
        ("n0", "side_grasp(obj=fanta)"), ("n0", "lift_up(obj=fanta)")]
    assert all("failed (scripted)" in f.reason for f in failed)


def test_the_re_plan_hears_which_ways_were_refused_before_moving(fanta_graph, fanta_state):
    """The side grasp fails once and knocks the can over, and is then refused (the can is no
    longer upright); lift up is tried and fails. The planner hears the side grasp as refused
    and lift up as tried and failed (a delivery refused from a hold is re-planned as a regrasp,
    one that failed on the way is not)."""
    def knock_over(world, skill):
        world.facts = world.facts.apply([], [sg.Upright("fanta")])

    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 1, "lift_up": 5},
                             on_fail=knock_over)
    planner = _Replanner()
    sg.Executor(sg.ExecutorConfig(max_replans=1)).run(fanta_graph, world, planner=planner)
    failed = planner.contexts[0].failed
    assert [(str(f.invocation), f.refused) for f in failed] == [
        ("side_grasp(obj=fanta)", True), ("lift_up(obj=fanta)", False)]


def test_a_failure_is_forgotten_once_a_later_node_has_moved_the_object(fanta_state):
    """The side grasp fails; after the re-plan, lift up takes the can and the delivery fails:
    the second re-plan hears of the delivery alone. What failed with the can where it stood
    says nothing of it now (a refused arm may reach it where a pass put it down)."""
    g = sg.SkillGraph()
    g.add("side_grasp", {"obj": "fanta"}, id="grasp")
    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 5, "deliver": 5})
    planner = _Replanner()
    report = sg.Executor(sg.ExecutorConfig(max_replans=2)).run(g, world, planner=planner)
    assert not report.ok and report.replans == 2
    first, second = ([str(f.invocation) for f in c.failed] for c in planner.contexts)
    assert first == ["side_grasp(obj=fanta)"]
    assert second == ["deliver(obj=fanta)"]


def test_recovery_keeps_what_was_done(fanta_state):
    """A failure at the second node re-plans from there: the grasp is not repeated."""
    seen = []

    class FromHere(sg.Planner):
        def plan(self, instruction, observation, context):
            seen.append([str(d) for d in context.done])
            g = sg.SkillGraph()
            g.add("deliver", {"obj": "fanta"})
            return Plan(graph=g)

    g = sg.SkillGraph()
    a = g.add("side_grasp", {"obj": "fanta"})
    g.add("deliver", {"obj": "fanta"}, after=a)
    world = sg.SymbolicWorld(fanta_state, failures={"deliver": 2})
    report = sg.Executor().run(g, world, planner=FromHere())
    assert report.ok
    assert seen == [["side_grasp(obj=fanta)"]]
    assert [n.status for n in report.nodes] == ["success", "failure", "success"]


def test_failure_without_planner_reports_and_skips(fanta_graph, fanta_state):
    world = sg.SymbolicWorld(fanta_state, failures={"side_grasp": 9, "lift_up": 9})
    report = sg.Executor().run(fanta_graph, world)
    assert not report.ok
    assert report.reason.startswith("node n0 failed: lift_up(obj=fanta, arm=right): failed (scripted)")
    assert report.nodes[1].status == "skipped"
    assert sg.OnTable("fanta") in world.state()


def test_run_graph_raises_on_failure(fanta_graph, fanta_state):
    with pytest.raises(sg.ExecutionError, match="node n0 failed"):
        sg.run_graph(fanta_graph, sg.SymbolicWorld(fanta_state, failures={"side_grasp": 9, "lift_up": 9}))


def test_invalid_graph_does_not_move(fanta_state):
    g = sg.SkillGraph()
    g.add("deliver", {"obj": "fanta"})
    world = sg.SymbolicWorld(fanta_state)
    with pytest.raises(sg.GraphValidationError):
        sg.Executor().run(g, world)
    assert world.state() == fanta_state


def test_fallback_planner_records_why():
    class Down(sg.Planner):
        name = "vlm"

        def plan(self, *a):
            raise sg.BackendError("endpoint unreachable")

    class Rules(sg.Planner):
        name = "rules"

        def plan(self, *a):
            g = sg.SkillGraph()
            g.add("side_grasp", {"obj": "fanta"})
            return Plan(graph=g, planner="rules")

    plan = sg.FallbackPlanner([Down(), Rules()], fallback_on=(sg.BackendError, sg.PlanningError)).plan(
        "I want Fanta", sg.Observation(), PlanningContext())
    assert plan.planner == "rules"
    assert plan.trace[0].step == "fallback" and "vlm failed: endpoint unreachable" in plan.trace[0].detail


def test_fallback_planner_does_not_swallow_final_answers():
    class Nothing(sg.Planner):
        def plan(self, *a):
            raise sg.ObjectNotFoundError("unicorn", ["fanta"])

    with pytest.raises(sg.ObjectNotFoundError):
        sg.FallbackPlanner([Nothing(), Nothing()], final=(sg.ObjectNotFoundError,)).plan(
            "I want a unicorn", sg.Observation(), PlanningContext())


class _RefusingWorld(sg.SymbolicWorld):
    """A symbolic world whose ``refuse`` skill's behaviour is refused at setup (an infeasible
    key pose), counting how often it was searched; ``moved`` changes the facts in between."""

    def __init__(self, facts, refuse: str):
        super().__init__(facts)
        self.refuse, self.searched = refuse, 0

    def behaviour(self, skill, params):
        if skill.name != self.refuse:
            return super().behaviour(skill, params)
        world = self

        class Refused(sg.world.ApplyEffects):
            def setup(self):
                world.searched += 1
                raise sg.InfeasibleError(f"{skill.name} of fanta", ["the forearm hits the hand"])

        return Refused(skill, params, self)


class _SameGraph(sg.Planner):
    """Re-plans the delivery of the held can, as a planner with no other way does."""

    name = "same"

    def __init__(self, world=None, moves: bool = False):
        self.world, self.moves, self.calls = world, moves, 0

    def plan(self, instruction, observation, context):
        self.calls += 1
        if self.moves:  # something was nudged between the tries: the state is not the same
            self.world.facts = self.world.facts.apply([sg.Present(f"crumb{self.calls}")], [])
        g = sg.SkillGraph()
        g.add("deliver", {"obj": "fanta", "to": "hand"})
        return Plan(graph=g, planner=self.name)


@pytest.mark.parametrize("moves", [False, True])
def test_a_refusal_from_the_same_state_is_not_searched_again(fanta_state, moves):
    """Both re-plans offer the refused delivery again: from the same state it is answered from
    the memo (searched once, said so, the same reason); once the state changed, searched again."""
    held = fanta_state.apply([sg.Holding("right", "fanta")], [sg.HandEmpty("right"), sg.OnTable("fanta")])
    world = _RefusingWorld(held, refuse="deliver")
    g = sg.SkillGraph()
    g.add("deliver", {"obj": "fanta", "to": "hand"})
    events = []
    report = sg.Executor(sg.ExecutorConfig(max_replans=2), on_event=events.append).run(
        g, world, planner=_SameGraph(world, moves))
    assert not report.ok and report.replans == 2
    assert world.searched == (3 if moves else 1)
    reasons = {a.reason for n in report.nodes for a in n.attempts}
    assert reasons == {"deliver of fanta is infeasible: the forearm hits the hand"}
    assert sum("as from this same state before" in e for e in events) == (0 if moves else 2)
