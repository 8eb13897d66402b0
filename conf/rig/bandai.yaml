# Bandai Namco Research Motiondataset 1/2 rig (22 joints, every joint 6 channels, centimetres).
# Same map format as cmu_motionbuilder.yaml. Bones lie along each joint's local X axis (Maya joint
# orient), so the bind pose (all rotations zero) is no T-pose at all: the retarget computes the rig's
# rest rotations from the bind offsets and the common skeleton's rest directions.
# joint_Root is a ground-level parent that does not move; Hips carries the translation.
# No fingers: LeftHandIndex1 / RightHandIndex1 are a point 4 cm beyond the wrist along the hand's own
# bone axis (local +X on the left, -X on the right, as the forearm->hand offsets run), about the length
# of the common skeleton's hand bone (wrist -> index base, 3.85 cm); only its direction matters, the
# common bone length is imposed. The End Sites are all zero-length.
joints:
  Hips: Hips
  LeftUpLeg: UpperLeg_L
  LeftLeg: LowerLeg_L
  LeftFoot: Foot_L
  LeftToeBase: Toes_L
  RightUpLeg: UpperLeg_R
  RightLeg: LowerLeg_R
  RightFoot: Foot_R
  RightToeBase: Toes_R
  Spine: Spine
  Spine1: Chest
  Neck1: Neck
  Head: Head
  LeftArm: UpperArm_L
  LeftForeArm: LowerArm_L
  LeftHand: Hand_L
  LeftHandIndex1: {joint: Hand_L, offset_m: [0.04, 0.0, 0.0]}
  RightArm: UpperArm_R
  RightForeArm: LowerArm_R
  RightHand: Hand_R
  RightHandIndex1: {joint: Hand_R, offset_m: [-0.04, 0.0, 0.0]}
required: [Hips, Spine, Chest, Neck, Head, UpperArm_L, LowerArm_L, Hand_L, UpperArm_R, LowerArm_R, Hand_R,
           UpperLeg_L, LowerLeg_L, Foot_L, Toes_L, UpperLeg_R, LowerLeg_R, Foot_R, Toes_R]
# Rest-pose directions where this rig differs from the common skeleton: for a common joint, the unit
# direction (global, Y up, facing +Z, left on +X) of the bone that ends at it, in this rig's rest pose.
# Measured on Bandai walks by pipelines/derive_common21.py:
# - LeftToeBase / RightToeBase (ankle -> ball): Bandai's ankle joint sits higher above the sole than
#   CMU's, so this bone points further down with the foot flat: median direction in the body's heading
#   frame during flat-foot stance, corrected by CMU's stance-vs-rest difference. The retarget opens the
#   shin-foot angle by the difference between the common rest angle and this one.
# - the hips' children (LeftUpLeg, RightUpLeg, Spine) and the chest's (Neck1, LeftArm, RightArm): the
#   bind pose puts the clavicles straight up, not the rig's real layout, so the rest layout is the
#   median over frames of the children's directions in the frame that best aligns them to the common
#   rest, mirrored left/right. The common skeleton keeps its own layout and follows only the swing of
#   each child away from this one (e.g. shrugs).
rest_directions:
  LeftToeBase: [0.1525, -0.6227, 0.7675]
  RightToeBase: [-0.1525, -0.6227, 0.7675]
  LeftUpLeg: [0.9471, -0.3152, 0.0604]
  RightUpLeg: [-0.9471, -0.3152, 0.0604]
  Spine: [0.0000, 0.9821, -0.1883]
  Neck1: [0.0000, 1.0000, -0.0011]
  LeftArm: [0.6340, 0.7732, -0.0160]
  RightArm: [-0.6340, 0.7732, -0.0160]
