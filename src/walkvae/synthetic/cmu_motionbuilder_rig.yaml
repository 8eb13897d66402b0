# The CMU Motionbuilder (cgspeed) rig: 31 joints in depth-first order, offsets in CMU units
# (1 unit = 0.056444 m), the mean over the 197 CMU files in ../shared/mocap/cmu made left/right symmetric.
# Used by walkvae.synthetic to write clips that the pipeline reads exactly like CMU BVH files.
name: cmu_motionbuilder
root_channels: [Xposition, Yposition, Zposition, Zrotation, Yrotation, Xrotation]
joint_channels: [Zrotation, Yrotation, Xrotation]
joints:
  - {name: Hips, parent: null, offset: [0.0000, 0.0000, 0.0000]}
  - {name: LHipJoint, parent: Hips, offset: [0.0000, 0.0000, 0.0000]}
  - {name: LeftUpLeg, parent: LHipJoint, offset: [1.5941, -1.7914, 0.7034]}
  - {name: LeftLeg, parent: LeftUpLeg, offset: [2.4403, -6.7045, 0.0000]}
  - {name: LeftFoot, parent: LeftLeg, offset: [2.6610, -7.3111, 0.0000]}
  - {name: LeftToeBase, parent: LeftFoot, offset: [0.2111, -0.5800, 2.1401], end_site: [0.0000, 0.0000, 1.1141]}
  - {name: RHipJoint, parent: Hips, offset: [0.0000, 0.0000, 0.0000]}
  - {name: RightUpLeg, parent: RHipJoint, offset: [-1.5941, -1.7914, 0.7034]}
  - {name: RightLeg, parent: RightUpLeg, offset: [-2.4403, -6.7045, 0.0000]}
  - {name: RightFoot, parent: RightLeg, offset: [-2.6610, -7.3111, 0.0000]}
  - {name: RightToeBase, parent: RightFoot, offset: [-0.2111, -0.5800, 2.1401], end_site: [0.0000, 0.0000, 1.1141]}
  - {name: LowerBack, parent: Hips, offset: [0.0000, 0.0000, 0.0000]}
  - {name: Spine, parent: LowerBack, offset: [0.0000, 2.0597, -0.1656]}
  - {name: Spine1, parent: Spine, offset: [0.0000, 2.0687, -0.0155]}
  - {name: Neck, parent: Spine1, offset: [0.0000, 0.0000, 0.0000]}
  - {name: Neck1, parent: Neck, offset: [0.0000, 1.6906, 0.1663]}
  - {name: Head, parent: Neck1, offset: [0.0000, 1.6723, -0.2980], end_site: [0.0000, 1.7293, -0.1206]}
  - {name: LeftShoulder, parent: Spine1, offset: [0.0000, 0.0000, 0.0000]}
  - {name: LeftArm, parent: LeftShoulder, offset: [3.2466, 0.9962, -0.2713]}
  - {name: LeftForeArm, parent: LeftArm, offset: [5.2689, 0.0000, 0.0000]}
  - {name: LeftHand, parent: LeftForeArm, offset: [3.4236, 0.0000, 0.0000]}
  - {name: LeftFingerBase, parent: LeftHand, offset: [0.0000, 0.0000, 0.0000]}
  - {name: LeftHandIndex1, parent: LeftFingerBase, offset: [0.6314, 0.0000, 0.0000], end_site: [0.5090, 0.0000, 0.0000]}
  - {name: LThumb, parent: LeftHand, offset: [0.0000, 0.0000, 0.0000], end_site: [0.5168, 0.0000, 0.5168]}
  - {name: RightShoulder, parent: Spine1, offset: [0.0000, 0.0000, 0.0000]}
  - {name: RightArm, parent: RightShoulder, offset: [-3.2466, 0.9962, -0.2713]}
  - {name: RightForeArm, parent: RightArm, offset: [-5.2689, 0.0000, 0.0000]}
  - {name: RightHand, parent: RightForeArm, offset: [-3.4236, 0.0000, 0.0000]}
  - {name: RightFingerBase, parent: RightHand, offset: [0.0000, 0.0000, 0.0000]}
  - {name: RightHandIndex1, parent: RightFingerBase, offset: [-0.6314, 0.0000, 0.0000], end_site: [-0.5090, 0.0000, 0.0000]}
  - {name: RThumb, parent: RightHand, offset: [0.0000, 0.0000, 0.0000], end_site: [-0.5168, 0.0000, 0.5168]}
