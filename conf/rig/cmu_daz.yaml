# CMU mocap on cgspeed's "Daz-friendly" BVH rig (43 joints, centimetres; ../shared/mocap/cmu_daz).
# Same map format as cmu_motionbuilder.yaml. In-between joints folded away: lButtock / rButtock (between
# hip and the hip joints lThigh / rThigh) and lCollar / rCollar (between chest and the shoulders
# lShldr / rShldr), absorbed by the hips' and chest's child layouts. No toe joint: the foot's End Site
# is the ball of the foot. The fingers: the index finger's base joint.
joints:
  Hips: hip
  LeftUpLeg: lThigh
  LeftLeg: lShin
  LeftFoot: lFoot
  LeftToeBase: {end_site: lFoot}
  RightUpLeg: rThigh
  RightLeg: rShin
  RightFoot: rFoot
  RightToeBase: {end_site: rFoot}
  Spine: abdomen
  Spine1: chest
  Neck1: neck
  Head: head
  LeftArm: lShldr
  LeftForeArm: lForeArm
  LeftHand: lHand
  LeftHandIndex1: lIndex1
  RightArm: rShldr
  RightForeArm: rForeArm
  RightHand: rHand
  RightHandIndex1: rIndex1
required: [hip, abdomen, chest, neck, head, lShldr, lForeArm, lHand, rShldr, rForeArm, rHand,
           lThigh, lShin, lFoot, rThigh, rShin, rFoot]
# The bind pose is an upright T-pose facing +Z, but with bent elbows and wrists (forearm 17° and index
# finger 36° forward of the upper arm), a head tilted forward of its neck where the common skeleton's
# tilts back. These bones' rest directions are their bind directions (global, Y up, facing +Z), so
# the retarget takes those bends out (in the plane of the bone and its parent bone). The knees are
# bent 7.7° at rest (shin 6.5° back of the thigh, thigh 1.1° forward of vertical): LeftFoot / RightFoot
# give the shin turned with the thigh onto the common thigh (whose rest is splayed 20°, the Daz thigh's
# is vertical), so the retarget straightens the knee by the rest bend and raises the body to match
# (retarget.knee_bend_lift); without them the whole Daz body sat about 2 cm low, knees forward. The
# hips and chest follow the source's bone directions as they are.
rest_directions:
  LeftFoot: [0.3234, -0.9369, -0.1324]
  RightFoot: [-0.3234, -0.9369, -0.1324]
  Head: [0.0, 0.9855, 0.1699]
  LeftHand: [0.9538, 0.0327, 0.2986]
  RightHand: [-0.9538, 0.0327, 0.2986]
  LeftHandIndex1: [0.8066, 0.0975, 0.5830]
  RightHandIndex1: [-0.8066, 0.0975, 0.5830]
