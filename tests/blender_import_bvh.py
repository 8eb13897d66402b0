"""Run inside Blender (blender -b --python THIS -- in.bvh out.json): import a BVH with Blender's own
importer and dump every bone head per frame in world coordinates (used by test_export_blender.py)."""
import builtins
import json
import sys

import bpy

_open = builtins.open
# Debian's Blender 3.4 runs on Python 3.11, where its BVH importer's open(path, "rU") fails: drop the "U".
builtins.open = lambda file, mode="r", *a, **k: _open(file, mode.replace("U", ""), *a, **k)
args = sys.argv[sys.argv.index("--") + 1:]
path, out = args[0], args[1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, rotate_mode="NATIVE", use_fps_scale=False,
                        update_scene_fps=True, update_scene_duration=True)
arm = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"][0]
scene = bpy.context.scene
frames = {}
start, end = scene.frame_start, scene.frame_end
for f in range(start, end + 1):
    scene.frame_set(f)
    frames[f] = {b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}
json.dump({"start": start, "end": end, "bones": [b.name for b in arm.pose.bones], "frames": frames}, open(out, "w"))
print("BLENDER_OK", len(frames), len(arm.pose.bones))
