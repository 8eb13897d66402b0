# @package _global_
# A plain CMU BVH download (the cgspeed conversion, no INDEX.tsv): the walking set as an explicit clip
# list: walks, 90-degree and veering turns, uneven-terrain walks, the forward/backward/sideways mix and
# the walk-to-run clip; no runs, jumps, dance or boxing. Subjects come from the file names.
defaults:
  - cmu
data:
  name: cmu_download
  sources:
    cmu:
      index: null
      categories: null
      clips: [
        02_01.bvh, 02_02.bvh, 03_01.bvh, 03_02.bvh, 03_03.bvh, 03_04.bvh, 05_01.bvh, 06_01.bvh, 07_01.bvh, 07_02.bvh,
        07_03.bvh, 07_04.bvh, 07_05.bvh, 07_06.bvh, 07_07.bvh, 07_08.bvh, 07_09.bvh, 07_10.bvh, 07_11.bvh, 07_12.bvh,
        09_12.bvh, 10_04.bvh, 12_01.bvh, 12_02.bvh, 12_03.bvh, 16_11.bvh, 16_12.bvh, 16_13.bvh, 16_14.bvh, 16_15.bvh,
        16_16.bvh, 16_17.bvh, 16_18.bvh, 16_19.bvh, 16_20.bvh, 16_21.bvh, 16_22.bvh, 16_23.bvh, 16_24.bvh, 16_25.bvh,
        16_26.bvh, 16_27.bvh, 16_28.bvh, 16_29.bvh, 16_30.bvh, 16_31.bvh, 16_32.bvh, 16_33.bvh, 16_34.bvh, 16_47.bvh,
        16_58.bvh, 17_03.bvh, 26_01.bvh, 27_01.bvh, 29_01.bvh, 32_01.bvh, 32_02.bvh, 35_01.bvh, 35_02.bvh, 35_03.bvh,
        35_04.bvh, 35_05.bvh, 35_06.bvh, 35_07.bvh, 35_08.bvh, 35_09.bvh, 35_10.bvh, 35_11.bvh, 35_12.bvh, 35_13.bvh,
        35_14.bvh, 35_15.bvh, 35_16.bvh, 35_28.bvh, 35_29.bvh, 35_30.bvh, 35_31.bvh, 35_32.bvh, 35_33.bvh, 35_34.bvh,
        49_01.bvh, 127_04.bvh
      ]
