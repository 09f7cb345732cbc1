"""Add a real robot: the Panda from example-robot-data, scaffolded, finished, checked.

Step by step in examples/README.md. Needs `pip install example-robot-data` (it is skipped, with a
line saying so, when the package is absent).
"""

import sys
import tempfile
from pathlib import Path

from skillgraph.profiles.check import check_profile
from skillgraph.profiles.packages import PackageNotFound, resolve_package_uri
from skillgraph.profiles.scaffold import scaffold
from skillgraph.robot import load_profile

HERE = Path(__file__).resolve().parent
URI = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"

try:
    urdf = resolve_package_uri(URI)
except PackageNotFound:
    print("example-robot-data is not installed: pip install example-robot-data; skipping")
    sys.exit(0)

# 1. Scaffold a profile from the URDF: joints, limits, the gripper, candidate frames, TODOs.
with tempfile.TemporaryDirectory() as tmp:
    draft = scaffold("panda", urdf, Path(tmp) / "panda")
    todos = [line for line in draft.read_text().splitlines() if "TODO" in line]
    print(f"scaffolded {draft.name} with {len(todos)} TODOs; it loads as is:")
    print(
        "  ", load_profile(draft).arms["right"].ee_frame, load_profile(draft).hands["right"].joints
    )

# 2. The finished profile (home, base, workspace, camera, grasp heights done by hand).
profile = load_profile(HERE / "robots" / "panda" / "profile.toml")

# 3. Check it: Pinocchio vs PyBullet, limits, self-collision, frames, camera, reach.
report = check_profile(
    profile, samples=20, step_m=0.1, png=Path(tempfile.gettempdir()) / "reach-panda.png"
)
for r in report.results:
    print(f"{r.name:15s} {'pass' if r.ok else 'FAIL'}  {r.detail}")
print("reachability map:", report.png)
assert report.ok, report.failed
