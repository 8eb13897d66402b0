# Stage `features` (keys features.*) and stage `normalize` (keys features.normalize.*).
# Library: walkvae.features (local_frame, factors, windows, normalize).
in_dir: ${paths.data}/retarget        # reads <in_dir>/<source>.npz for every source in data.sources
out_dir: ${paths.data}/features       # writes windows.npz + manifest.json
fps: 60.0                             # the frame rate the windows expect; clips at another rate are skipped

# Body frame: facing = (LeftArm - RightArm) + (LeftUpLeg - RightUpLeg) crossed with up, the `across`
# vector Gaussian-smoothed over time with this sigma in seconds (0.333 s = Holden et al.'s 20 frames at 60 fps).
facing_sigma_s: 0.333
ground_percentile: 5.0                # clip ground = this percentile over frames of the lowest foot joint's height
joints:                               # joint roles on the common skeleton (names from conf/skeleton/common21.yaml)
  root: Hips
  left_shoulder: LeftArm
  right_shoulder: RightArm
  left_hip: LeftUpLeg
  right_hip: RightUpLeg
  left_foot: [LeftFoot, LeftToeBase]  # ankle first: step lengths are measured between the ankles
  right_foot: [RightFoot, RightToeBase]

contacts:                             # a foot joint touches the ground when it is low AND slow
  heights: [0.06, 0.04]               # metres above its local ground, per foot joint (ankle, toe)
  speed: 0.5                          # m/s
  local_ground_s: 1.0                 # local ground = the joint's lowest height within this centred window (s); null = clip ground
  min_contact_s: 0.05                 # shorter contacts are dropped
  min_gap_s: 0.05                     # shorter gaps between contacts are filled

window:
  length: 61                          # frames (1 s at 60 fps)
  stride: 10                          # frames between window starts

# Splits by subject, never by window. Subjects named nowhere follow `unlisted`:
#   hash  -> val / test / train by a stable CRC-32 of "<source>/<subject>" with the probabilities below
#   train | val | test -> all of them in that split.
# CMU: val and test hold out whole performers. Nearly all of CMU's turning walks (16 clips, both ways) are
# subject 16's, so 16 is a test subject: a test split that can carry the turning claim needs >= 10 clips
# turning each way (../shared/EVALUATION.md). Training keeps turns from 03, 17, 26 and 27 (mostly left).
splits:
  unlisted: hash
  hash_fractions: {val: 0.15, test: 0.15}
  sources:
    cmu:
      train: ["02", "03", "06", "07", "09", "10", "127", "17", "26", "27", "35"]
      val: ["12", "32"]
      test: ["05", "16", "29", "49"]

normalize:
  in_path: ${paths.data}/features/windows.npz
  out_dir: ${paths.data}/normalize    # writes stats.npz (mean, std) + windows.npz (X normalised)
  fit_split: train                    # statistics come from this split only
  std_floor: 1.0e-3                   # std = max(std, floor): channels that never move (root local x, z) stay finite
