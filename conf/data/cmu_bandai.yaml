# @package _global_
defaults:
  - cmu
  - bandai
data:
  name: cmu_bandai
  ingest_dep: ${paths.mocap_root}
