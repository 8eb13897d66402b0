# @package _global_
# The synthetic gait set (stage `synthesize`, conf/synthetic/default.yaml): BVH on the CMU Motionbuilder rig
# with the true factors in INDEX.tsv (true_step_left, true_step_right, true_turning_deg_s, true_cadence,
# true_speed), which ingest keeps in every clip's meta. Needs no motion capture files.
data:
  name: synthetic
  ingest_dep: ${synthetic.out_dir}   # written by the synthesize stage, so DVC runs it first
  sources:
    synthetic:
      root: ${synthetic.out_dir}
      glob: "*.bvh"
      rig: cmu_motionbuilder
      unit_scale: 0.056444
      fps: null
      tpose: false
      index: ${synthetic.out_dir}/INDEX.tsv
      categories: [walk, walk_turn]
      clips: null
      subject_pattern: "^(syn\\d+)_"
      category_pattern: null   # the categories come from INDEX.tsv
# Subject splits for this source (merged into features.splits.sources): whole body variants held out.
features:
  splits:
    sources:
      synthetic:
        train: [syn01, syn02, syn04, syn05, syn07, syn08]
        val: [syn03]
        test: [syn06]
