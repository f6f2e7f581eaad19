"""Motion-capture input: a BVH reader and the mapping of BVH skeletons to the 28 project joints."""

from hsi_sim.mocap.bvh import BvhJoint, BvhMotion, read_bvh, resample
from hsi_sim.mocap.to_skeleton import bvh_to_joints, detect_rig, load_clip, mocap_root

__all__ = ["BvhJoint", "BvhMotion", "read_bvh", "resample", "bvh_to_joints", "detect_rig", "load_clip",
           "mocap_root"]
