"""fgs.hand: the hand description, its kinematics, coupling law, collision shapes and URDF.

``load_hand(name_or_path) -> HandModel``; ``HandModel.fk(joints (K, 8)) -> HandPose``;
``HandModel.signed_distance(points_palm, link_frames)``; ``fgs.hand.urdf.write_urdf``.
"""

from fgs.hand.kinematics import HandPose, fk
from fgs.hand.model import JOINT_NAMES, HandModel, load_hand

__all__ = ["JOINT_NAMES", "HandModel", "HandPose", "fk", "load_hand"]
