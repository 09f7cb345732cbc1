"""Tooling for robot profiles.

Check one (``check``), scaffold one from a URDF (``scaffold``), resolve ``package://`` URIs
(``packages``), map what each skill's grasp can reach (``reach``).

Nothing heavy is imported here: ``skillgraph.robot`` uses :mod:`.packages` at load time.
"""
