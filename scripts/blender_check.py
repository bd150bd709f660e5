"""Checks a BVH written by motion-studio in Blender's own BVH importer.

    blender -b --factory-startup --python scripts/blender_check.py -- clip.bvh clip.json

Imports `clip.bvh` with Blender's default settings (Y up, axis_forward -Z, scale 1),
reads every bone's head in world space on every frame, converts Blender's Z-up
back to Y-up metres, and compares with `clip.json`, the world positions
motion-studio's own FK gives for the same file (`motion-studio convert clip.bvh
clip.json`). Prints the mean and largest distance and exits non-zero past 1 mm.
"""
import json
import math
import sys

import builtins

import bpy

# Debian's Blender 3.4 importer opens files with mode "rU", which Python 3.11
# removed; accept it as "r" so the importer itself runs unchanged.
_open = builtins.open
builtins.open = lambda file, mode="r", *a, **k: _open(file, mode.replace("U", ""), *a, **k)

argv = sys.argv[sys.argv.index("--") + 1:]
bvh_path, json_path = argv[0], argv[1]
clip = json.load(open(json_path))

bpy.ops.import_anim.bvh(filepath=bvh_path, axis_forward="-Z", axis_up="Y", global_scale=1.0,
                        frame_start=1, use_fps_scale=False, rotate_mode="NATIVE")
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
scene = bpy.context.scene
worst, total, count = 0.0, 0.0, 0
for f, frame in enumerate(clip["positions"]):
    scene.frame_set(f + 1)
    for j, name in enumerate(clip["joints"]):
        bone = arm.pose.bones.get(name)
        if bone is None:
            sys.exit(f"Blender lost joint {name}")
        p = arm.matrix_world @ bone.head
        # Blender (x, y, z) Z-up, centimetres  ->  ours (x, y, z) Y-up, metres.
        ours = (p.x / 100.0, p.z / 100.0, -p.y / 100.0)
        d = math.dist(ours, frame[j])
        worst = max(worst, d)
        total += d
        count += 1
print(f"blender: {len(clip['positions'])} frames, {len(clip['joints'])} joints, "
      f"mean {total / count * 1000:.4f} mm, max {worst * 1000:.4f} mm")
sys.exit(0 if worst < 1e-3 else 1)
