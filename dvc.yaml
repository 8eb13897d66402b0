# The code deps of each stage (pipelines/, src/, conf/ entries) are generated from its script's imports:
# `python -m walkvae.dvcgraph --write` (tests/test_dvcgraph.py fails when they are stale). Data deps are by hand,
# every data path templated from the params key the stage reads it from (`paths.*` moves them all).
# Commands run `python` from PATH, the project's environment activated (`make`, `source .venv/bin/activate`):
# a `dvc exp run --temp/--queue` runs them in a temporary copy of the project, which has no .venv; with
# PYTHONPATH=src, so that they run that copy's walkvae, not the one the environment installed.
stages:
  synthesize:
    cmd: PYTHONPATH=src python pipelines/synthesize.py
    deps:
      - pipelines/synthesize.py
      - src/walkvae/config.py
      - src/walkvae/errors.py
      - src/walkvae/files.py
      - src/walkvae/motion/bvh.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/fk.py
      - src/walkvae/motion/ik.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/synthesize.py
      - src/walkvae/synthetic/__init__.py
      - src/walkvae/synthetic/cmu_motionbuilder_rig.yaml
      - src/walkvae/synthetic/dataset.py
      - src/walkvae/synthetic/gait.py
      - src/walkvae/synthetic/plot.py
      - src/walkvae/synthetic/rig.py
      - src/walkvae/synthetic/walker.py
    params:
      - synthetic
    outs:
      - ${synthetic.out_dir}
    plots:
      - ${synthetic.plot}
  ingest:
    cmd: PYTHONPATH=src python pipelines/ingest.py
    deps:
      - pipelines/ingest.py
      - conf/rig
      - src/walkvae/config.py
      - src/walkvae/data/__init__.py
      - src/walkvae/data/ingest.py
      - src/walkvae/data/tpose.py
      - src/walkvae/errors.py
      - src/walkvae/files.py
      - src/walkvae/io.py
      - src/walkvae/motion/bvh.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/fk.py
      - src/walkvae/motion/ik.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/retarget.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/ingest.py
      - ${data.ingest_dep}
    params:
      - data.sources
      - ingest.out_dir
      - ingest.manifest
      - ingest.tpose_arm_max_elevation_deg
      - ingest.tpose_jump_deg
      - ingest.tpose_blend_growth
      - ingest.tpose_blend_max_s
      - ingest.bvh
    outs:
      - ${ingest.out_dir}
  resample:
    cmd: PYTHONPATH=src python pipelines/resample.py
    deps:
      - pipelines/resample.py
      - src/walkvae/config.py
      - src/walkvae/errors.py
      - src/walkvae/files.py
      - src/walkvae/io.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/resample.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/resample.py
      - ${ingest.out_dir}
    params:
      - data.sources
      - ingest.out_dir
      - resample.fps
      - resample.out_dir
    outs:
      - ${resample.out_dir}
  retarget:
    cmd: PYTHONPATH=src python pipelines/retarget.py
    deps:
      - pipelines/retarget.py
      - conf/rig
      - src/walkvae/config.py
      - src/walkvae/data/__init__.py
      - src/walkvae/data/ingest.py
      - src/walkvae/data/tpose.py
      - src/walkvae/errors.py
      - src/walkvae/files.py
      - src/walkvae/io.py
      - src/walkvae/motion/bvh.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/fk.py
      - src/walkvae/motion/ik.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/resample.py
      - src/walkvae/motion/retarget.py
      - src/walkvae/motion/rig_check.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/motion/stickfig.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/retarget.py
      - ${retarget.in_dir}
    params:
      - data.sources
      - skeleton
      - retarget
    outs:
      - ${retarget.out_dir}
    plots:
      - ${retarget.plot.out}
  features:
    cmd: PYTHONPATH=src python pipelines/features.py
    deps:
      - pipelines/features.py
      - conf/skeleton/common21.yaml
      - src/walkvae/common_skeleton.py
      - src/walkvae/config.py
      - src/walkvae/errors.py
      - src/walkvae/features/__init__.py
      - src/walkvae/features/factors.py
      - src/walkvae/features/local_frame.py
      - src/walkvae/features/windows.py
      - src/walkvae/files.py
      - src/walkvae/io.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/fk.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/features.py
      - ${features.in_dir}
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
      - retarget.report
    outs:
      - ${features.out_dir}/windows.npz
      - ${features.out_dir}/manifest.json:
          cache: false
  normalize:
    cmd: PYTHONPATH=src python pipelines/normalize.py
    deps:
      - pipelines/normalize.py
      - src/walkvae/config.py
      - src/walkvae/errors.py
      - src/walkvae/features/__init__.py
      - src/walkvae/features/normalize.py
      - src/walkvae/files.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/normalize.py
      - ${features.normalize.in_path}
    params:
      - features.normalize
    outs:
      - ${features.normalize.out_dir}/stats.npz
      - ${features.normalize.out_dir}/windows.npz
  train:
    cmd: PYTHONPATH=src python pipelines/train.py
    deps:
      - pipelines/train.py
      - conf/skeleton/common21.yaml
      - src/walkvae/common_skeleton.py
      - src/walkvae/config.py
      - src/walkvae/data/__init__.py
      - src/walkvae/data/datamodule.py
      - src/walkvae/errors.py
      - src/walkvae/features/__init__.py
      - src/walkvae/features/local_frame.py
      - src/walkvae/features/mirror.py
      - src/walkvae/features/normalize.py
      - src/walkvae/files.py
      - src/walkvae/models/__init__.py
      - src/walkvae/models/beta_schedule.py
      - src/walkvae/models/callbacks.py
      - src/walkvae/models/conv_vae.py
      - src/walkvae/models/directory.py
      - src/walkvae/models/foot_skate.py
      - src/walkvae/models/lit_vae.py
      - src/walkvae/models/plots.py
      - src/walkvae/models/progress.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/train.py
      - src/walkvae/tracking.py
      - src/walkvae/train.py
      - ${train.data.windows}
      - ${train.data.stats}
    params:
      - model
      - trainer
      - train
    outs:
      # files, not the folder: the pca stage writes models/vae/sliders.npz beside them. Every out is a pure
      # function of the deps and params; models/vae/mlflow_run.json (this run's MLflow id) is written beside
      # them but is no out, so that a re-run with nothing changed leaves dvc.lock as it was.
      - ${train.out_dir}/vae.pt
      - ${train.out_dir}/decoder.pt
      - ${train.out_dir}/model.ckpt
      - ${train.out_dir}/stats.npz
      - ${train.out_dir}/config.json:
          cache: false
      - ${train.out_dir}/history.json:
          cache: false
    metrics:
      - ${train.metrics_file}:
          cache: false
    plots:
      - ${train.out_dir}/loss_curves.png:
          cache: false
  pca:
    cmd: PYTHONPATH=src python pipelines/pca.py
    deps:
      - pipelines/pca.py
      - conf/skeleton/common21.yaml
      - src/walkvae/analysis/__init__.py
      - src/walkvae/analysis/baseline.py
      - src/walkvae/analysis/calibration.py
      - src/walkvae/analysis/claims.py
      - src/walkvae/analysis/codes.py
      - src/walkvae/analysis/decouple.py
      - src/walkvae/analysis/disentanglement.py
      - src/walkvae/analysis/encoding.py
      - src/walkvae/analysis/evaluate.py
      - src/walkvae/analysis/gait.py
      - src/walkvae/analysis/ground_truth.py
      - src/walkvae/analysis/latent.py
      - src/walkvae/analysis/pca.py
      - src/walkvae/analysis/plots.py
      - src/walkvae/analysis/quality.py
      - src/walkvae/analysis/report.py
      - src/walkvae/analysis/stats.py
      - src/walkvae/analysis/windows.py
      - src/walkvae/common_skeleton.py
      - src/walkvae/config.py
      - src/walkvae/errors.py
      - src/walkvae/features/__init__.py
      - src/walkvae/features/factors.py
      - src/walkvae/features/local_frame.py
      - src/walkvae/features/normalize.py
      - src/walkvae/features/windows.py
      - src/walkvae/files.py
      - src/walkvae/io.py
      - src/walkvae/models/__init__.py
      - src/walkvae/models/conv_vae.py
      - src/walkvae/models/directory.py
      - src/walkvae/models/plots.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/fk.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/motion/stickfig.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/pca.py
      - src/walkvae/tracking.py
      - ${analysis.windows}
      - ${analysis.stats}
      - ${analysis.model_dir}/vae.pt
      - ${analysis.model_dir}/config.json
      - ${analysis.model_dir}/stats.npz
    params:
      - analysis.model_dir
      - analysis.windows
      - analysis.stats
      - analysis.batch_size
      - analysis.seed
      - analysis.tracking_uri
      - analysis.artifact_path
      - analysis.pca
    outs:
      - ${analysis.pca.out}
  evaluate:
    cmd: PYTHONPATH=src python pipelines/evaluate.py
    deps:
      - pipelines/evaluate.py
      - conf/skeleton/common21.yaml
      - src/walkvae/analysis/__init__.py
      - src/walkvae/analysis/baseline.py
      - src/walkvae/analysis/calibration.py
      - src/walkvae/analysis/claims.py
      - src/walkvae/analysis/codes.py
      - src/walkvae/analysis/decouple.py
      - src/walkvae/analysis/disentanglement.py
      - src/walkvae/analysis/encoding.py
      - src/walkvae/analysis/evaluate.py
      - src/walkvae/analysis/gait.py
      - src/walkvae/analysis/ground_truth.py
      - src/walkvae/analysis/latent.py
      - src/walkvae/analysis/pca.py
      - src/walkvae/analysis/plots.py
      - src/walkvae/analysis/quality.py
      - src/walkvae/analysis/report.py
      - src/walkvae/analysis/stats.py
      - src/walkvae/analysis/windows.py
      - src/walkvae/common_skeleton.py
      - src/walkvae/config.py
      - src/walkvae/errors.py
      - src/walkvae/features/__init__.py
      - src/walkvae/features/factors.py
      - src/walkvae/features/local_frame.py
      - src/walkvae/features/normalize.py
      - src/walkvae/features/windows.py
      - src/walkvae/files.py
      - src/walkvae/io.py
      - src/walkvae/models/__init__.py
      - src/walkvae/models/conv_vae.py
      - src/walkvae/models/directory.py
      - src/walkvae/models/plots.py
      - src/walkvae/motion/conventions.py
      - src/walkvae/motion/fk.py
      - src/walkvae/motion/quat.py
      - src/walkvae/motion/skeleton.py
      - src/walkvae/motion/stickfig.py
      - src/walkvae/project.py
      - src/walkvae/sections.py
      - src/walkvae/stages/__init__.py
      - src/walkvae/stages/evaluate.py
      - src/walkvae/tracking.py
      - ${analysis.windows}
      - ${analysis.stats}
      - ${analysis.model_dir}/vae.pt
      - ${analysis.model_dir}/config.json
      - ${analysis.model_dir}/stats.npz
      - ${analysis.model_dir}/history.json
      - ${analysis.pca.out}
    params:
      - analysis
      - data.sources
      - features.fps
      - features.joints
      - features.contacts
      - skeleton.joints
    # the DVC metric is the dozen numbers a person compares (dvc metrics show/diff, dvc exp show); the full
    # report beside it is an out
    metrics:
      - ${paths.reports}/headline.json:
          cache: false
    outs:
      - ${analysis.evaluate.metrics}:
          cache: false
      - ${analysis.evaluate.claims_table}:
          cache: false
    plots:
      - ${analysis.evaluate.plots}/loss_curves.png:
          cache: false
      - ${analysis.evaluate.plots}/slider_grid_first_pose.png:
          cache: false
      - ${analysis.evaluate.plots}/slider_strips.png:
          cache: false
      - ${analysis.evaluate.plots}/slider_vs_proxy.png:
          cache: false
      - ${analysis.evaluate.plots}/latent_correlation.png:
          cache: false
      - ${analysis.evaluate.plots}/slider_proxy_spearman.png:
          cache: false
      - ${analysis.evaluate.plots}/slider_extremes.gif:
          cache: false
      - ${analysis.evaluate.plots}/slider_sweeps.png:
          cache: false
      - ${analysis.evaluate.plots}/pca5_sweeps.png:
          cache: false
      - ${analysis.evaluate.plots}/phase_circle.png:
          cache: false
