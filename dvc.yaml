stages:
  ingest:
    cmd: .venv/bin/python pipelines/ingest.py
    deps:
      - pipelines/ingest.py
      - src/walkvae/data/ingest.py
      - src/walkvae/motion/bvh.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/fk.py
      - src/walkvae/io.py
      - ${paths.mocap_root}
    params:
      - data.sources
      - ingest.out_dir
      - ingest.manifest
      - ingest.tpose_arm_max_elevation_deg
      - ingest.tpose_jump_deg
    outs:
      - data/ingest
  resample:
    cmd: .venv/bin/python pipelines/resample.py
    deps:
      - pipelines/resample.py
      - src/walkvae/data/resample_stage.py
      - src/walkvae/motion/resample.py
      - src/walkvae/motion/quat.py
      - src/walkvae/io.py
      - data/ingest
    params:
      - data.sources
      - ingest.out_dir
      - resample.fps
      - resample.out_dir
    outs:
      - data/resample
  features:
    cmd: .venv/bin/python pipelines/features.py
    deps:
      - pipelines/features.py
      - src/walkvae/features/local_frame.py
      - src/walkvae/features/factors.py
      - src/walkvae/features/windows.py
      - data/retarget
    params:
      - data.sources
      - features.in_dir
      - features.out_dir
      - features.fps
      - features.facing_sigma_s
      - features.ground_percentile
      - features.joints
      - features.contacts
      - features.window
      - features.splits
    outs:
      - data/features/windows.npz
      - data/features/manifest.json:
          cache: false
  normalize:
    cmd: .venv/bin/python pipelines/normalize.py
    deps:
      - pipelines/normalize.py
      - src/walkvae/features/normalize.py
      - data/features/windows.npz
    params:
      - features.normalize
    outs:
      - data/normalize/stats.npz
      - data/normalize/windows.npz
