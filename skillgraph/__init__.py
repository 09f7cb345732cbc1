"""skillgraph: a spoken-style request and one camera frame -> a checked graph of manipulation skills,
executed on a robot (an implementation of RGMP-S).

The public API: everything a user needs to declare skills, planners and robots lives here.
"""

from skillgraph.errors import (
    AmbiguousTargetError,
    BackendError,
    CheckpointError,
    DuplicateNameError,
    ExecutionError,
    GraphError,
    GraphValidationError,
    InfeasibleError,
    ObjectNotFoundError,
    PlanningError,
    ProfileError,
    RegistryError,
    SkillGraphError,
    UnknownNameError,
)
from skillgraph.graph import Invocation, SkillGraph
from skillgraph.planning import (
    FallbackPlanner,
    GraphFilePlanner,
    Percept,
    Plan,
    Planner,
    PlanningContext,
    TraceStep,
)
from skillgraph.predicates import (
    ApproachClear,
    Delivered,
    HandEmpty,
    Holding,
    Inside,
    Lifted,
    Not,
    OnTable,
    Poured,
    Predicate,
    Present,
    Shaken,
    ShapeIs,
    State,
    Upright,
)
from skillgraph.registry import load_robot, planners, register_planner, register_skill, robots, skills
from skillgraph.robot import RobotProfile, load_profile
from skillgraph.runtime import Executor, ExecutorConfig, RunReport, run_graph
from skillgraph.skill import Arm, Effects, Skill, SkillParams
from skillgraph.world import Behaviour, Observation, Status, SymbolicWorld, World

__version__ = "0.1.0"

__all__ = [name for name in dir() if not name.startswith("_")]
