# CMU mocap, cgspeed "Motionbuilder-friendly" BVH rig (31 joints, CMU units; see ../shared/mocap/README.md).
# joints: common joint (conf/skeleton/common21.yaml) -> source point. A point is a joint name, a list of
#   alternatives (the first present in a clip's skeleton wins), {end_site: J} (J's End Site) or
#   {joint: J, offset_m: [x, y, z]} (a fixed point in J's local frame, metres). The point's joint also
#   drives the common joint's rotation.
# The kept joints are the 21 of Holden et al. 2016; the zero-length in-between joints (LHipJoint,
# RHipJoint, LowerBack, Neck, LeftShoulder, RightShoulder, LeftFingerBase, RightFingerBase) are folded
# into their parents' bones (the hips and chest take a Procrustes fit of their children's directions,
# which absorbs their animation). The fingers: LeftHandIndex1 is the cgspeed index-finger joint; one
# CMU file (01_01) names it LFingers, listed as an alternative.
# The bind pose (all rotations zero) is the rest pose: a T-pose facing +Z, feet flat, so no
# rest_directions (see bandai.yaml for their meaning); the hips' and chest's child layouts are the bind's.
joints:
  Hips: Hips
  LeftUpLeg: LeftUpLeg
  LeftLeg: LeftLeg
  LeftFoot: LeftFoot
  LeftToeBase: LeftToeBase
  RightUpLeg: RightUpLeg
  RightLeg: RightLeg
  RightFoot: RightFoot
  RightToeBase: RightToeBase
  Spine: Spine
  Spine1: Spine1
  Neck1: Neck1
  Head: Head
  LeftArm: LeftArm
  LeftForeArm: LeftForeArm
  LeftHand: LeftHand
  LeftHandIndex1: [LeftHandIndex1, LFingers]
  RightArm: RightArm
  RightForeArm: RightForeArm
  RightHand: RightHand
  RightHandIndex1: [RightHandIndex1, RFingers]
# Source joints a clip must have (beyond the mapped ones, which must exist anyway).
required: [Hips, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, RightUpLeg, RightLeg, RightFoot, RightToeBase,
           Spine, Spine1, Neck1, Head, LeftArm, LeftForeArm, LeftHand, RightArm, RightForeArm, RightHand]
rest_directions: {}
