"""Headless Blender check that a glTF/GLB file imports as expected (run by ``test_blender_import.py``).

    blender -b --python-exit-code 1 --python tests/export/blender_import_gltf.py -- FILE.glb EXPECTED.json

``EXPECTED.json``: ``{"joints": 55, "frames": 20, "fps": 30.0, "vertices": 0}`` and optionally
``"posed": {"frame": 3, "names": [...], "positions": [[x, y, z], ...], "tolerance": 1e-3}`` (world joint
positions in glTF's Y-up frame at a 0-based frame, compared with the posed bone heads; Blender's importer
maps glTF (x, y, z) to Blender (x, -z, y)). glTF stores key times, not frames: the scene is set to ``fps``
before importing, so the action spans ``frames`` frames exactly when the keys are at ``k / fps`` seconds. Any
failed check raises, which ``--python-exit-code 1`` turns into exit code 1. The last line printed is
``MOTIONCRAFT_BLENDER_RESULT {json}`` with what Blender saw.

Debian's Blender 3.4 glTF importer needs numpy in Blender's Python (``apt-get install python3-numpy``) and
still uses ``np.bool``, which numpy 1.24 removed: the alias is restored before importing.
"""

import json
import sys

import bpy
import numpy

if not hasattr(numpy, "bool"):  # numpy >= 1.24 dropped the alias the Blender 3.4 importer uses
    numpy.bool = bool


def _import(path: str, fps: float) -> tuple:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps
    result = bpy.ops.import_scene.gltf(filepath=path)
    if result != {"FINISHED"}:
        raise RuntimeError(f"import_scene.gltf returned {result}")
    armatures = [obj for obj in scene.objects if obj.type == "ARMATURE"]
    meshes = [obj for obj in scene.objects if obj.type == "MESH"]
    if len(armatures) != 1:
        raise RuntimeError(f"expected one armature, got {len(armatures)}")
    return armatures[0], meshes


def _observe(armature, meshes) -> dict:
    action = armature.animation_data.action if armature.animation_data else None
    if action is None:
        raise RuntimeError("the imported armature has no action")
    start, end = action.frame_range
    keyed = {round(k.co[0]) for fc in action.fcurves for k in fc.keyframe_points}
    return {
        "joints": len(armature.data.bones),
        "frames": int(round(end - start)) + 1,
        "keyed_frames": len(keyed),
        "first_frame": start,
        "fps": bpy.context.scene.render.fps / bpy.context.scene.render.fps_base,
        "vertices": sum(len(m.data.vertices) for m in meshes),
        "skinned": all(any(mod.type == "ARMATURE" and mod.object == armature for mod in m.modifiers) for m in meshes),
        "bone_names": [bone.name for bone in armature.data.bones][:3],
    }


def _posed_error(armature, posed: dict, start: float) -> float:
    bpy.context.scene.frame_set(int(round(start)) + posed["frame"])
    bpy.context.view_layer.update()
    worst = 0.0
    for name, want in zip(posed["names"], posed["positions"], strict=True):
        head = armature.matrix_world @ armature.pose.bones[name].head
        got = (head.x, head.z, -head.y)  # Blender Z-up back to glTF's Y-up
        worst = max(worst, max(abs(g - w) for g, w in zip(got, want, strict=True)))
    return worst


def main(argv: list) -> None:
    args = argv[argv.index("--") + 1 :] if "--" in argv else []
    if len(args) != 2:
        raise SystemExit("usage: blender -b --python-exit-code 1 --python blender_import_gltf.py -- FILE EXPECTED.json")
    path, expected_path = args
    with open(expected_path, encoding="utf-8") as fh:
        expected = json.load(fh)
    armature, meshes = _import(path, expected["fps"])
    seen = _observe(armature, meshes)
    if "posed" in expected:
        seen["posed_error"] = _posed_error(armature, expected["posed"], seen["first_frame"])
    print("MOTIONCRAFT_BLENDER_RESULT " + json.dumps(seen), flush=True)

    failures = []
    if seen["joints"] != expected["joints"]:
        failures.append(f"bones {seen['joints']} != {expected['joints']}")
    if seen["frames"] != expected["frames"] or seen["keyed_frames"] != expected["frames"]:
        failures.append(f"action frames {seen['frames']} ({seen['keyed_frames']} keyed) != {expected['frames']}")
    if seen["vertices"] != expected["vertices"]:
        failures.append(f"mesh vertices {seen['vertices']} != {expected['vertices']}")
    if meshes and not seen["skinned"]:
        failures.append("the mesh is not bound to the armature")
    if "posed" in expected and not seen["posed_error"] <= expected["posed"].get("tolerance", 1e-3):
        failures.append(f"posed joints differ by up to {seen['posed_error']:.2e} at frame {expected['posed']['frame']}")
    if failures:
        raise RuntimeError("; ".join(failures))


main(sys.argv)
