"""Built-in robot profiles: one folder each, ``profile.toml`` + URDF, registered by entry point.

Each entry point resolves to a function returning the profile file, the same contract a user's
package follows to ship a robot.
"""

from pathlib import Path

_HERE = Path(__file__).resolve().parent


def humanoid() -> Path:
    """Upper-body humanoid: torso on a stand, head RGB camera, two 6-DoF arms, 6-DoF hands."""
    return _HERE / "humanoid" / "profile.toml"


def desktop() -> Path:
    """Desktop dual-arm: two 6-DoF arms with parallel-jaw grippers, overhead RGB camera."""
    return _HERE / "desktop" / "profile.toml"


def aloha() -> Path:
    """ALOHA-style: two ViperX-300-class 6-DoF arms, parallel grippers, central + wrist cameras."""
    return _HERE / "aloha" / "profile.toml"
