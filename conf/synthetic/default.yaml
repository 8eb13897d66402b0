# The synthetic gait data set (walkvae.synthetic; DVC stage `synthesize`): a procedural walker on the CMU
# Motionbuilder rig with known factors, written as BVH + INDEX.tsv like a CMU download. Select it as the
# pipeline's data with `data=synthetic` (conf/data/synthetic.yaml).
out_dir: ${paths.data}/synthetic
plot: ${paths.reports}/plots/synthetic.png   # stick figures of one turning clip (side and top view)
seed: 0
clips: 240
fps: 120.0
duration_s: [3.0, 5.0]        # per clip, uniform
unit_scale: 0.056444          # metres per BVH unit (CMU units, as the CMU files)
# Subjects: body variants of the rig template, clips go to them in turn. Per subject: `scale` (whole body,
# default 1) and part factors `legs`, `torso`, `arms`, `width` (hip and shoulder spread). The default
# subjects differ in torso, arms and width but share the template's legs, which are the common skeleton's
# (retarget scale 1): so the true step lengths hold unchanged after retargeting. A subject with a different
# scale or legs is fine, but the retarget then rescales its steps by about 1 / (scale * legs).
subjects:
  syn01: {torso: 0.92, arms: 0.94, width: 0.95}
  syn02: {torso: 0.96, arms: 1.06, width: 1.04}
  syn03: {torso: 1.00, arms: 0.98, width: 0.92}
  syn04: {torso: 1.04, arms: 1.02, width: 1.08}
  syn05: {torso: 1.08, arms: 0.96, width: 1.00}
  syn06: {torso: 0.94, arms: 1.08, width: 1.02}
  syn07: {torso: 1.02, arms: 0.92, width: 0.97}
  syn08: {torso: 1.06, arms: 1.04, width: 1.05}
# Ground-truth factors, drawn independently per clip (uniform).
factors:
  step_length_m: [0.45, 0.75]   # each foot's own: planar ankle distance at its contact onset
  cadence_steps_s: [1.6, 2.2]   # steps per second (speed follows: about mean step x cadence)
  turning_deg_s: 40.0           # heading rate uniform in [-40, 40] deg/s (+ = left) ...
  straight_fraction: 0.25       # ... except this fraction of clips, which walk straight (category walk)
# How the walker moves (lengths in metres at body scale 1, scaled with the body; angles in degrees).
style:
  stance_fraction: 0.6          # of the stride each foot is planted
  step_width: 0.10              # lateral distance between the left and right footprints
  ankle_height: 0.062           # ankle above the ground plane with the foot flat (toe joint at 0.029)
  swing_clearance: 0.09         # extra ankle height in mid swing
  toe_lift_deg: 10.0            # toes up in mid swing
  heel_rise_deg: 25.0           # heel up at toe-off: the foot rolls about its toes ...
  heel_off: 0.6                 # ... from this fraction of its stance on
  bob: 0.02                     # pelvis rise from double to single support
  sway: 0.02                    # pelvis shift towards the stance foot
  pelvis_yaw_deg: 5.0           # pelvis rotation with the forward leg (the chest counter-rotates)
  pelvis_roll_deg: 4.0          # pelvis drop on the swing side
  lean_deg: 4.0                 # chest forward lean
  head_pitch_deg: -4.0          # head up against the lean
  arm_drop_deg: 84.0            # arms down from the T-pose
  arm_swing_deg_per_m: 30.0     # arm swing amplitude per metre of mean step length
  elbow_deg: 18.0               # elbow bend at rest ...
  elbow_swing: 0.6              # ... plus this fraction of the forward arm swing
  midstance_extension: 0.97     # hip-ankle distance / leg length at most, in mid stance
  max_extension: 0.985          # ... and at any time (the pelvis is lowered for long steps)
style_jitter: 0.15              # per clip, each style amplitude scaled by 1 + U(-0.15, 0.15) (nuisance)
