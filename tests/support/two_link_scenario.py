"""The two-link scenario text several test modules write (the full schema, short runs).

Every table of the scenario schema with the paper's two-link set-up; what the
tests vary (name, duration, robot, disturbance, saturation, controllers) are
arguments. Placeholders such as ``"{duration}"`` pass through for a later
``str.format``.
"""

__all__ = ["two_link_scenario"]

_DISTURBANCES = {
    "sine": 'kind = "sine"\namplitude = 5.0\nomega = 3.0\nphase = 0.0\njoints = "all"',
    "none": 'kind = "none"',
}


def two_link_scenario(
    *,
    name: str,
    description: str,
    duration,
    controllers: str,
    robot: str = "two_link_payload",
    disturbance: str = "sine",
    saturate: bool = False,
) -> str:
    """The scenario TOML text; ``controllers`` is the text of its controller tables."""
    return f"""
name = "{name}"
description = "{description}"
duration = {duration}

[robot]
spec = "{robot}"
locked_joints = []
coulomb_velocity_scale = 0.0
viscous = 0.1
coulomb = 0.1

[perturbation]
mass = 0.15
inertia = 0.15
friction = 0.15
seed = "none"

[disturbance]
{_DISTURBANCES[disturbance]}

[reference]
kind = "paper_two_link"

[initial]
q0 = [0.0, 0.0]
v0 = [0.0, 0.0]

[simulation]
dt = 0.001
substeps = 1
saturate = {"true" if saturate else "false"}
noise_q = 0.0
noise_v = 0.0
noise_seed = "none"

{controllers.strip()}
"""
