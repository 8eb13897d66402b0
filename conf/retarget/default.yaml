# retarget stage (src/walkvae/motion/retarget.py; rig maps in conf/rig/<rig>.yaml, named by
# data.sources.<name>.rig). The rigs are also composed here under retarget.rigs so DVC tracks their
# contents as params; a rig file not listed here is still loaded from conf/rig/ by name.
defaults:
  - /rig@rigs.cmu_motionbuilder: cmu_motionbuilder
  - /rig@rigs.bandai: bandai
  - /rig@rigs.cmu_daz: cmu_daz
  - _self_

in_dir: ${paths.data}/resample
out_dir: ${paths.data}/retarget
report: ${paths.data}/retarget/report.json
rig_dir: conf/rig
# The source's toe contact level per clip = this percentile of both toes' heights over the clip.
ground_percentile: 5.0
# A toe is in contact when it is within height_m of the contact level and its horizontal speed is
# under speed_mps (used for the contact-height and foot-sliding figures of the report).
contact:
  height_m: 0.03
  speed_mps: 0.4
ik:
  legs: true          # two-bone IK of each leg: the ball of the foot onto the source's (mapped) ball
  # two-bone IK of each arm: the wrist onto the source's, relative to the shoulder. Off: the arms follow
  # the source's bone directions, which two rigs agree on, where the wrist's place depends on the source's
  # arm proportions (Motionbuilder vs Daz-style hands 5.51 -> 4.15 cm, README, The same clips on two rigs)
  arms: false
  lower_root: true    # lower the hips where a foot target is out of the leg's reach ...
  root_smooth_s: 0.1  # ... smoothly: running max over ±2σ then a Gaussian of σ (seconds)
# Plausible ranges of the rig checks (src/walkvae/motion/rig_check.py): `walkvae rig check` and this
# stage's report give a warning for each figure outside them. Set from the good maps (cmu_motionbuilder,
# cmu_daz, bandai: 367 clips, walks and runs, Motionbuilder and Daz all of them, Bandai every third),
# with a margin; a swapped pair of legs, a joint mapped to its parent or a wrong unit scale lands far outside.
checks:
  pelvis_pitch_max_deg: 30.0       # |pelvis pitch| against where the feet point (up to 27: CMU 17_03, stealthy)
  pelvis_yaw_max_deg: 45.0         # |pelvis yaw| against where the feet point (up to 21)
  facing_max_deg: 75.0             # hip line / shoulder line facing vs the feet (up to 53; swapped: ~175)
  legs_lateral_min_m: 0.0          # mean offset of the left leg (hip, knee, ankle) to the left (0.05 to 0.26)
  layout_max_deg: 25.0             # hips / chest child off its fitted rest layout, median (up to 16)
  bone_direction_max_deg: 30.0     # worst bone's median angle, result vs source (up to 18: arm IK)
  contact_toe_height_m: [0.0, 0.08]  # balls of the feet above the ground during contact (3 to 5 cm)
  below_ground_m: 0.03             # a foot joint this far under the ground ...
  below_ground_max_fraction: 0.1   # ... in at most this share of the frames (up to 0.045)
  scale_range: [0.6, 1.6]          # the retarget's body scale (0.95 to 1.10; a unit error: 0.01, 5.6, 100)
  bone_length_ratio_range: [0.3, 3.0]  # source bone length x scale / common length (0.48 to 2.56)
  min_bone_m: 0.02                 # bones shorter than this on the common skeleton are not length-checked
  bind_legs_max_deg: 120.0         # bind legs (hip -> ankle) from straight down (0 to 3; Bandai 87, its hips layout given; +Y bones: 180)
plot:
  out: ${paths.reports}/plots/retarget.png
  # Preferred clip per source for the figure (the first retargeted clip when absent).
  clips:
    cmu: "02_01"
    bandai: dataset-1_walk_normal_001
  # Sources the figure shows even when data.sources leaves them out: read, resampled and retargeted
  # from one BVH file just for the figure (skip_frames drops a leading T-pose frame). None by default:
  # such a file is no dep of the stage, so the figure (a DVC output) would depend on whether this
  # machine has it. An entry whose file is missing fails the stage. For example
  #   cmu: {file: "${paths.mocap_root}/cmu/02_01.bvh", rig: cmu_motionbuilder, unit_scale: 0.056444, skip_frames: 1}
  #   bandai: {file: "${paths.mocap_root}/bandai/dataset-1_walk_normal_001.bvh", rig: bandai, unit_scale: 0.01, skip_frames: 0}
  extra: {}
  frames: 6          # stick figures drawn per clip
  seconds: 1.2       # spread over this much of the clip from its start
