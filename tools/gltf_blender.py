"""What Blender's glTF importer makes of a glTF or GLB file, as JSON.

    blender -b --factory-startup --python tools/gltf_blender.py -- FILE T1,T2,... OUT.json

writes {"objects": [[name, type, parent, parent bone], ...], "armatures": [{"name", "bones",
"parents"}], "meshes": [{"name", "armature", "groups", "vertices"}], "fps"} to OUT.json: every
object Blender made, each armature's bones (names as in the file) and their parents (None for
a root bone), and each mesh's Armature modifier target, vertex groups and world vertices at
each time; "heads" has each armature's bones' world heads at each time. Positions are in
metres, in glTF's Y-up axes: (x, z, -y) of Blender's Z-up (x, y, z).
The importer puts glTF time t on frame t * fps, so time t is read at that frame and subframe.
tests/test_gltf.py runs it to check that Blender imports the export as an armature that moves
as the BVH does; Blender's own Python runs it (Debian: apt-get install blender), with the NumPy
of the first Python 3 on PATH (the tests put theirs first).
"""

import json
import math
import sys

import bpy
import numpy

if not hasattr(numpy, "bool"):  # Blender 3.4's importer uses numpy.bool, which NumPy 1.24 to 1.26 lack
    numpy.bool = numpy.bool_


def gltf_axes(point) -> list[float]:
    """A point of Blender's Z-up world in glTF's Y-up axes."""
    return [point[0], point[2], -point[1]]


def main() -> None:
    path, times, out = sys.argv[sys.argv.index("--") + 1:]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    objects = list(bpy.data.objects)
    armatures = [o for o in objects if o.type == "ARMATURE"]
    meshes = [o for o in objects if o.type == "MESH"]
    report = {
        "objects": [[o.name, o.type, o.parent.name if o.parent else None, o.parent_bone or None] for o in objects],
        "armatures": [{"name": a.name, "bones": [b.name for b in a.data.bones],
                       "parents": [b.parent.name if b.parent else None for b in a.data.bones]} for a in armatures],
        "meshes": [{"name": m.name, "groups": [g.name for g in m.vertex_groups], "vertices": [],
                    "armature": [d.object.name for d in m.modifiers if d.type == "ARMATURE" and d.object]}
                   for m in meshes],
        "heads": [[] for _ in armatures],
        "fps": fps,
    }
    for t in map(float, times.split(",")):
        frame = t * fps
        whole = math.floor(frame)
        scene.frame_set(whole, subframe=frame - whole)
        graph = bpy.context.evaluated_depsgraph_get()
        for k, armature in enumerate(armatures):
            report["heads"][k].append([gltf_axes(armature.matrix_world @ bone.head) for bone in armature.pose.bones])
        for k, mesh in enumerate(meshes):
            evaluated = mesh.evaluated_get(graph)
            report["meshes"][k]["vertices"].append(
                [gltf_axes(evaluated.matrix_world @ v.co) for v in evaluated.data.vertices])
    with open(out, "w", encoding="utf-8") as handle:
        json.dump(report, handle)


main()
