"""01 - Declare a new skill in Python, register it, and run it in a dry-run graph.

A skill is a class: a name, typed parameters, preconditions and effects. Nothing here needs torch
or a simulator. Run: python examples/01_declare_a_skill.py
To see it in the CLI: SKILLGRAPH_PLUGINS=examples/01_declare_a_skill.py skillgraph skills
"""

import skillgraph as sg


class Shake(sg.Skill):
    """Shake a held can (to annoy whoever opens it)."""

    name = "shake"
    description = "Shake the held object a few times."
    motion = "gesture"

    class Params(sg.SkillParams):
        obj: str
        arm: sg.Arm = "right"
        times: int = 3

    def preconditions(self, p):
        return [sg.Holding(p.arm, p.obj)]

    def effects(self, p):
        return sg.Effects(add=[sg.Lifted(p.obj)])


sg.register_skill(Shake)  # a package would list it under the "skillgraph.skills" entry points

if __name__ == "__main__":
    graph = sg.SkillGraph()
    grasp = graph.add("side_grasp", {"obj": "sprite"})
    shake = graph.add("shake", {"obj": "sprite", "times": 5}, after=grasp)
    graph.add("deliver", {"obj": "sprite"}, after=shake)

    world = sg.SymbolicWorld(graph.required_state())
    report = sg.Executor().run(graph, world)
    print("registered skills:", ", ".join(sg.skills.names()))
    print(graph)
    print("outcome:", report.outcome, "| final state:", ", ".join(report.final_state))
    assert report.ok and "Delivered(sprite, hand)" in report.final_state
