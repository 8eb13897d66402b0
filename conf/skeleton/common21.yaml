# The common 21-joint skeleton every rig is retargeted onto (the 21 of the 31 CMU joints that Holden et
# al. 2016 keep). Joints in depth-first order: parents come first. Offsets are metres in the rest pose
# (all rotations identity: a T-pose facing +Z, Y up, left on +X), the translation from the parent.
# How the numbers were obtained (pipelines/derive_common21.py, run once on ../shared/mocap/cmu):
#   per CMU subject (18, one file each) the vector of every kept bone in the cgspeed bind pose (folding
#   the zero-length in-between joints into it), then the mean length over subjects along the mean unit
#   direction; left and right averaged as mirror images, midline joints kept on x = 0.
name: common21
joints:
  - {name: Hips, parent: null, offset: [0.0000, 0.0000, 0.0000]}
  - {name: LeftUpLeg, parent: Hips, offset: [0.0890, -0.1012, 0.0416]}
  - {name: LeftLeg, parent: LeftUpLeg, offset: [0.1370, -0.3764, 0.0000]}
  - {name: LeftFoot, parent: LeftLeg, offset: [0.1502, -0.4126, 0.0000]}
  - {name: LeftToeBase, parent: LeftFoot, offset: [0.0107, -0.0294, 0.1180]}
  - {name: RightUpLeg, parent: Hips, offset: [-0.0890, -0.1012, 0.0416]}
  - {name: RightLeg, parent: RightUpLeg, offset: [-0.1370, -0.3764, 0.0000]}
  - {name: RightFoot, parent: RightLeg, offset: [-0.1502, -0.4126, 0.0000]}
  - {name: RightToeBase, parent: RightFoot, offset: [-0.0107, -0.0294, 0.1180]}
  - {name: Spine, parent: Hips, offset: [0.0000, 0.1156, -0.0105]}
  - {name: Spine1, parent: Spine, offset: [0.0000, 0.1161, -0.0001]}
  - {name: Neck1, parent: Spine1, offset: [0.0000, 0.0976, 0.0085]}
  - {name: Head, parent: Neck1, offset: [0.0000, 0.0970, -0.0160]}
  - {name: LeftArm, parent: Spine1, offset: [0.1870, 0.0620, -0.0126]}
  - {name: LeftForeArm, parent: LeftArm, offset: [0.2957, -0.0000, -0.0000]}
  - {name: LeftHand, parent: LeftForeArm, offset: [0.1844, 0.0000, 0.0000]}
  - {name: LeftHandIndex1, parent: LeftHand, offset: [0.0385, 0.0000, 0.0000]}
  - {name: RightArm, parent: Spine1, offset: [-0.1870, 0.0620, -0.0126]}
  - {name: RightForeArm, parent: RightArm, offset: [-0.2957, -0.0000, -0.0000]}
  - {name: RightHand, parent: RightForeArm, offset: [-0.1844, 0.0000, 0.0000]}
  - {name: RightHandIndex1, parent: RightHand, offset: [-0.0385, 0.0000, 0.0000]}
# Flat-foot heights above the ground of the ToeBase and foot (ankle) joints: per CMU walk (up to two
# per subject, 20 walks) the 5th percentile of their heights scaled to this leg length, median over clips.
# The retarget maps each clip's toe contact level onto toe_height_m (so the ground is y = 0).
ground:
  toe_height_m: 0.0291
  ankle_height_m: 0.0634
