# Synthesis: sliders (3) or latents (20) -> decoded clip -> global joint positions; appending clips;
# BVH export. Read by walkvae.synthesis (decode / sequence / export) and the app.
fps: 60.0
# Sliders are PCA coordinates in units of each component's standard deviation (z = mean + (s*scale) @ basis);
# requests outside [-slider_range, slider_range] are refused. Raw latents (prior N(0, 1)) likewise.
slider_range: 3.0
latent_range: 4.0
# Appending: each new clip is rotated/translated on the ground so that its first frame's root and heading
# equal the previous clip's last frame; the body-local pose difference at the seam is faded out over
# blend_frames frames. The seam frame itself is shared, so every appended clip adds model.n_frames - 1 frames.
blend_frames: 12
# How a new clip's leading leg is chosen: "swap" negates sliders 1 and 2 (the paper's rule), "none" keeps
# them, "auto" picks whichever of the two gives the smaller pose jump at the seam.
match_leading_leg: auto
# Project every generated clip onto the common skeleton's bone lengths (conf/skeleton; the training data
# has them exactly): bones never stretch, and the BVH export reproduces the shown walk exactly.
rigid_bones: true
torch_threads: 1           # intra-op threads for a batch-1 decode (more threads only add overhead)
export:
  unit_scale: 1.0          # metres per BVH unit (1.0: Blender's importer shows a 1.7 m figure at scale 1)
  rotation_channels: [Zrotation, Xrotation, Yrotation]
  end_site_fraction: 0.5   # End Site length as a fraction of the parent bone when the skeleton conf has none
  twist_min_sine: 0.2      # limb plane used for twist only where the limb is bent at least this much (sin)
