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

resample:
  fps: 60.0
  out_dir: ${paths.data}/resample

# Hydra runtime (not part of params.yaml): never chdir, so relative paths and MLflow URIs stay the project's.
hydra:
  job:
    chdir: false
