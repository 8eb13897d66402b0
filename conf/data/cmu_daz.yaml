# @package _global_
# The CMU clips of ../shared/mocap/cmu_daz on cgspeed's Daz-style rig (45 clips, 35 of them also in cmu/
# on the Motionbuilder rig; see ../shared/mocap/README.md). Frame 0 is a T-pose that blends into the
# motion over the next frames: tpose auto drops the whole blend.
data:
  name: cmu_daz
  ingest_dep: ${paths.mocap_root}/cmu_daz
  sources:
    cmu_daz:
      root: ${paths.mocap_root}/cmu_daz
      glob: "*.bvh"
      rig: cmu_daz
      unit_scale: 0.01       # centimetres
      fps: null
      tpose: auto
      index: null
      categories: null
      clips: null
      subject_pattern: "^(\\d+)_"
      category_pattern: null
