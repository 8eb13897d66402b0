stages:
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
