# @package _global_
# CMU walking set (cgspeed Motionbuilder rig) from ../shared/mocap/cmu, chosen by category in INDEX.tsv.
data:
  name: cmu
  # what the ingest stage depends on (one path: DVC interpolates no lists there)
  ingest_dep: ${paths.mocap_root}/cmu
  sources:
    cmu:
      root: ${paths.mocap_root}/cmu
      glob: "*.bvh"
      rig: cmu_motionbuilder
      unit_scale: 0.056444   # metres per CMU unit
      fps: null              # null = trust the header; a number overrides it
      tpose: auto            # auto | true | false: is frame 0 a T-pose to drop?
      index: ${paths.mocap_root}/cmu/INDEX.tsv   # tsv with file, subject, category columns
      categories: [walk, walk_turn, walk_uneven, walk_mixed_fwd_back_side, walk_to_run]
      clips: null            # explicit list of file names (for a plain CMU download without INDEX.tsv)
      subject_pattern: "^(\\d+)_"   # regex on the file name giving the subject id when there is no index
      category_pattern: null        # regex on the file name giving the category when there is no index
