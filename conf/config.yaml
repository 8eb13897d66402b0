# walkvae configuration root (Hydra). params.yaml is composed from this file; never edit params.yaml.
defaults:
  - data: synthetic   # needs no mocap files; data=cmu for the CMU walking set
  - skeleton: common21
  - retarget: default
  - features: default
  - model: conv_vae
  - trainer: cpu
  - train: default
  - analysis: default
  - synthesis: default
  - synthetic: default
  - app: default
  - _self_
  # `experiment=sweep` / `experiment=ae` (conf/experiment/*.yaml, package _global_) override the groups
  - experiment: null

paths:
  # Relative paths are relative to the project root (DVC runs stages from there).
  mocap_root: ../shared/mocap
  data: data
  models: models
  reports: reports

ingest:
  out_dir: ${paths.data}/ingest
  manifest: ${paths.data}/ingest/manifest.json
  # Frame 0 counts as a T-pose when its arms are near horizontal and it differs from frame 1 by more
  # than this many degrees on some joint (a source may also force tpose: true / false).
  tpose_arm_max_elevation_deg: 20.0
  tpose_jump_deg: 15.0
  # The motion after such a T-pose starts where the pose stops moving away from it: the first frame
  # after which the joints' mean distance from the T-pose grows by less than tpose_blend_growth (a
  # fraction) per frame (cgspeed's Daz-style files blend out of the T-pose over five frames; the
  # Motionbuilder ones start at frame 1), at most tpose_blend_max_s seconds in.
  tpose_blend_growth: 0.05
  tpose_blend_max_s: 0.1
  # Within those seconds, the frames before the root jumps faster than this (m/s) from one frame to the
  # next are no motion either (cgspeed files that hold the bind pose at the origin for a few frames
  # first: CMU 07_12 and 09_10). A source with tpose: false keeps every frame.
  lead_in_root_speed_mps: 20.0
  # What a BVH file may hold (walkvae.motion.bvh.BVHLimits); a file beyond any limit is skipped with
  # file:line: what. Real rigs: depth <= 11, <= 43 joints, |values| < 1000.
  bvh:
    max_depth: 64                 # joints from the root to the deepest one
    max_joints: 1000
    min_fps: 1.0                  # Frame Time (or a source's fps override) must give a rate in this range
    max_fps: 1000.0
    max_abs_rotation_deg: 1.0e+5  # |rotation channel|
    max_abs_length: 1.0e+6        # |OFFSET| and |position channel|, in file units

resample:
  fps: 60.0
  out_dir: ${paths.data}/resample

# Hydra runtime (not part of params.yaml): never chdir, so relative paths and MLflow URIs stay the project's.
hydra:
  job:
    chdir: false
