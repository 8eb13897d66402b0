# @package _global_
data:
  name: bandai
  ingest_dep: ${paths.mocap_root}/bandai
  sources:
    bandai:
      root: ${paths.mocap_root}/bandai
      glob: "dataset-*_walk*.bvh"
      rig: bandai
      unit_scale: 0.01
      fps: null
      tpose: false
      index: null
      categories: null
      clips: null
      subject_pattern: "^dataset-\\d+_[^_]+_([^_]+)_"   # the style stands in for the performer
      category_pattern: "^dataset-\\d+_([^_]+)_"   # the content (walk, walk-back, walk-turn-left ...)
