"""A scenario sized for the two-link arm with ``joint2`` locked (``--lock joint2``).

Its reference, initial state and gains are for one joint, so it runs only
with ``joint2`` locked (by ``--lock`` or by its own ``robot.locked_joints``).
``joint1`` tracks a small sinusoid around 2.5 rad, 0.64 rad inside its upper
position limit (pi, urdf/two_link_payload.urdf): the ``stiff`` PD stays
within 0.14 rad of it, inside the limits on every plant, while the ``soft``
PD (kp = kd = 0.01) lets the link fall through the top and beyond the limit
by about 1.9 rad on every plant.
"""

__all__ = ["one_joint_scenario"]


def one_joint_scenario(*, locked_joints: str = "[]", duration: float = 1.0) -> str:
    """The scenario TOML text; ``locked_joints`` is the TOML list of ``robot.locked_joints``."""
    return f"""
name = "one_joint"
description = "two-link arm with joint2 locked, joint1 near its upper limit"
duration = {duration}

[robot]
spec = "two_link_payload"
locked_joints = {locked_joints}
coulomb_velocity_scale = 0.0
viscous = 0.1
coulomb = 0.1

[perturbation]
mass = 0.15
inertia = 0.15
friction = 0.15
seed = "none"

[disturbance]
kind = "none"

[reference]
kind = "multisine"
offset = [2.5]
terms = [[0, 0.05, 10.0, 0.0]]

[initial]
q0 = [2.5]
v0 = [0.0]

[simulation]
dt = 0.001
substeps = 1
saturate = false
noise_q = 0.0
noise_v = 0.0
noise_seed = "none"

[controllers.stiff]
controller = "pd"
kp = 400.0
kd = 40.0

[controllers.soft]
controller = "pd"
kp = 0.01
kd = 0.01
"""
