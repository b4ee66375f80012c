"""Foot landmarks and centre of mass of a written BVH by other readers' forward kinematics.

The physics figures (``bench_physics.py``, ``tests/test_ground.py``) must not
trust the code that made the motion, so the file is read back by pybvh (and
by bvhio when it is installed) and posed by their own forward kinematics.
The heel is not a joint of the hierarchy: it is added to pybvh's topology as
an end site of each foot at the canonical skeleton's heel offset, and placed
from bvhio's world transform of the foot.  The centre of mass applies de
Leva's (1996) segment table (``biomotion.centre_of_mass_from_points``) to
those positions.
"""

from __future__ import annotations

import numpy as np

from biomotion import SEGMENTS, Skeleton, centre_of_mass_from_points

def pybvh_points(path, height_m: float) -> tuple[dict, float]:
    """``(points, frame_time)`` of a BVH file by pybvh's forward kinematics (metres)."""
    import pybvh
    from pybvh import FkTopology, frames_to_node_positions

    bvh = pybvh.read_bvh_file(str(path), world_up="+y")
    topo = bvh.fk_topology
    index = bvh.node_index
    heel = Skeleton.from_height(height_m).heel * 100.0  # the file is in centimetres
    n = len(topo.offsets)
    feet = [index["RightFoot"], index["LeftFoot"]]
    extended = FkTopology(np.vstack([topo.offsets, heel]),
                          np.concatenate([topo.parent_idx, feet]),
                          np.concatenate([topo.joint_idx, [-1, -1]]), list(topo.euler_orders))
    pos = frames_to_node_positions(extended, bvh.root_pos, bvh.joint_angles) / 100.0
    tips = bvh.joint_tips
    points = {seg: pos[:, index[seg]] for seg in SEGMENTS}
    for seg in ("Head", "RightHand", "LeftHand"):
        points[f"{seg}@site"] = pos[:, tips[seg]]
    for k, side in enumerate(("Right", "Left")):
        points[f"{side}Heel"] = pos[:, n + k]
        points[f"{side}Ball"] = pos[:, index[f"{side}Toe"]]
        points[f"{side}ToeTip"] = pos[:, tips[f"{side}Toe"]]
    points["COM"] = centre_of_mass_from_points(points)
    return points, float(bvh.frame_time)


def bvhio_points(path, height_m: float) -> tuple[dict, float] | None:
    """The same by bvhio's world transforms (slow: Python per frame), None without bvhio."""
    try:
        import bvhio
        import glm
    except ImportError:
        return None
    root = bvhio.readAsHierarchy(str(path))
    joints = {j.Name: j for j, _, _ in root.layout()}
    frames = len(root.Keyframes)
    skel = Skeleton.from_height(height_m)
    local = {f"{seg}@site": (seg, skel.end_sites[seg] * 100.0)
             for seg in ("Head", "RightHand", "LeftHand", "RightToe", "LeftToe")}
    local.update({f"{side}Heel": (f"{side}Foot", skel.heel[k] * 100.0)
                  for k, side in enumerate(("Right", "Left"))})
    out = {k: np.zeros((frames, 3)) for k in [*SEGMENTS, *local]}
    # bvhio re-orients each joint's local axes, so points are placed with the rotation of
    # the joint from its rest pose (the canonical offsets are rest-pose world vectors)
    root.loadRestPose()
    rest = {seg: glm.inverse(joints[seg].RotationWorld) for seg, _ in local.values()}
    for f in range(frames):
        root.loadPose(f)
        for seg in SEGMENTS:
            out[seg][f] = np.asarray(joints[seg].PositionWorld)
        for name, (seg, offset) in local.items():
            turn = joints[seg].RotationWorld * rest[seg]
            out[name][f] = out[seg][f] + np.asarray(turn * glm.vec3(*offset))
    points = {k: v / 100.0 for k, v in out.items()}
    for side in ("Right", "Left"):
        points[f"{side}Ball"] = points[f"{side}Toe"]
        points[f"{side}ToeTip"] = points[f"{side}Toe@site"]
    points["COM"] = centre_of_mass_from_points(points)
    return points, float(bvhio.readAsBvh(str(path)).FrameTime)
