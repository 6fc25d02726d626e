# SPDX-License-Identifier: Apache-2.0
# Blender's own importers on skincap's export, run headless by test_export_blender:
#   blender -b --factory-startup --python blender_check.py -- --obj A.obj --pc2 A.pc2 --bvh A.bvh \
#       --frames 0,3,9 --out result.json
# Imports the OBJ with a Mesh Cache modifier reading the PC2, and the BVH, with the import axes
# given explicitly (forward -Z, up Y: the importers' defaults, which turn skincap's Y-up export frame
# into Blender's Z-up world: (x, y, z) -> (x, -z, y)). Writes the evaluated world positions of the
# mesh vertices and of the joints (bone heads) at the requested skincap frames (Blender frame =
# skincap frame + 1) as JSON, for the test to compare with skincap's numbers.
import argparse
import json
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
ap = argparse.ArgumentParser()
ap.add_argument("--obj")
ap.add_argument("--pc2")
ap.add_argument("--bvh")
ap.add_argument("--frames", required=True)
ap.add_argument("--out", required=True)
a = ap.parse_args(argv)
frames = [int(f) for f in a.frames.split(",")]
scene = bpy.context.scene
out = {"blender": bpy.app.version_string}

if a.obj:
    bpy.ops.wm.obj_import(filepath=a.obj, forward_axis="NEGATIVE_Z", up_axis="Y")
    ob = bpy.context.selected_objects[0]
    mod = ob.modifiers.new("skincap", "MESH_CACHE")
    mod.cache_format = "PC2"
    mod.filepath = a.pc2
    mod.time_mode = "FRAME"
    mod.play_mode = "SCENE"
    # In "Frame" time mode Blender ignores the PC2 header's startFrame and reads sample
    # (frame - frame_start): Frame Start 1 puts sample 0 on frame 1, where the BVH importer puts
    # frame 0 of the BVH (docs/rig-format.md).
    mod.frame_start = 1.0
    mod.frame_scale = 1.0
    out["mesh_vertices"] = len(ob.data.vertices)
    out["mesh_faces"] = len(ob.data.polygons)
    mesh = {}
    for f in frames:
        scene.frame_set(f + 1)
        ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
        me = ev.to_mesh()
        mesh[str(f)] = [list(ob.matrix_world @ v.co) for v in me.vertices]
        ev.to_mesh_clear()
    out["mesh"] = mesh

if a.bvh:
    # Debian's Blender 3.4.1 runs on Python 3.11, which removed open()'s 'U' mode that its BVH
    # importer still passes ("ValueError: invalid mode: 'rU'"); the same mode without the U.
    import builtins

    import addon_utils
    addon_utils.enable("io_anim_bvh")
    from io_anim_bvh import import_bvh

    def _open(file, mode="r", *args, **kwargs):
        return builtins.open(file, mode.replace("U", ""), *args, **kwargs)

    import_bvh.open = _open
    bpy.ops.import_anim.bvh(filepath=a.bvh, axis_forward="-Z", axis_up="Y", global_scale=1.0,
                            frame_start=1, use_fps_scale=False, update_scene_fps=True,
                            update_scene_duration=True, rotate_mode="NATIVE")
    arm = bpy.context.object
    out["fps"] = scene.render.fps / scene.render.fps_base
    out["frame_end"] = scene.frame_end
    joints = {}
    for f in frames:
        scene.frame_set(f + 1)
        joints[str(f)] = {pb.name: list(arm.matrix_world @ pb.head) for pb in arm.pose.bones}
    out["joints"] = joints

with open(a.out, "w") as fp:
    json.dump(out, fp)
print("blender_check: wrote", a.out)
