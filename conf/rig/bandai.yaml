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
# Rest-pose directions where this rig differs from the common skeleton (global, Y up, facing +Z).
# Bandai's ankle joint sits higher above the sole than CMU's, so its ankle->ball bone points further
# down when the foot is flat. Measured by pipelines/derive_common21.py (median ankle->ball direction
# in the body's heading frame during flat-foot stance, Bandai walks), then rotated by the difference
# between CMU's stance and rest directions so that "flat" maps onto the common rest.
rest_directions:
  LeftFoot: [0.1525, -0.6227, 0.7675]
  RightFoot: [-0.1525, -0.6227, 0.7675]
