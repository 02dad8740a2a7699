"""The visual and collision geometry of a Robot, as Pinocchio GeometryModels.

Kept apart from :mod:`.robot` because only viewers need it: it resolves
mesh URIs against the robot's package folders and removes locked joints as
the dynamics model does.
"""

from __future__ import annotations

import pinocchio as pin

from .urdf import build_model, lock_configuration, native_output_captured

__all__ = ["geometry_models"]


def geometry_models(robot):
    """(visual_model, collision_model) of ``robot`` (a Robot) as Pinocchio GeometryModels.

    Mesh URIs (``package://``) are resolved against ``robot.package_dirs``.
    A repaired robot's geometry is read from its repaired URDF text
    (``robot.urdf_xml``). Locked joints are removed as in ``robot.model``.
    """
    full = build_model(robot.urdf_path, xml=robot.urdf_xml)
    geoms = []
    # urdfdom and the mesh loader print on the C-level streams: keep them quiet.
    with native_output_captured():
        for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
            if robot.urdf_xml is None:
                geoms.append(
                    pin.buildGeomFromUrdf(
                        full, str(robot.urdf_path), kind, package_dirs=robot.package_dirs
                    )
                )
            else:
                geoms.append(
                    pin.buildGeomFromUrdfString(
                        full, robot.urdf_xml, kind, package_dirs=robot.package_dirs
                    )
                )
    visual, collision = geoms
    if robot.locked_joints:
        ids = [full.getJointId(n) for n in robot.locked_joints]
        q_ref = lock_configuration(full, robot.locked_joints)
        _, (visual, collision) = pin.buildReducedModel(full, [visual, collision], ids, q_ref)
    return visual, collision
