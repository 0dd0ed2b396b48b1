"""Headless Blender check that a BVH file imports as expected (run by ``test_blender_import.py``).

    blender -b --python-exit-code 1 --python tests/export/blender_import_bvh.py -- FILE.bvh EXPECTED.json

``EXPECTED.json``: ``{"joints": 55, "frames": 20, "fps": 30.0, "height": 1.67, "height_tolerance": 0.02}``
(height in Blender units = metres at the importer's default scale 1.0, from the rest armature's bones),
optionally with ``"posed": {"frame": 3, "names": [...], "positions": [[x, y, z], ...], "tolerance": 1e-3}``:
world joint positions in the BVH's own Y-up frame at a 0-based frame, compared with the posed bone heads
(Blender's default import maps BVH (x, y, z) to Blender (x, -z, y)). Any
failed check raises, which ``--python-exit-code 1`` turns into exit code 1. The last line printed is
``MOTIONCRAFT_BLENDER_RESULT {json}`` with what Blender saw.

Blender 3.4 (Debian) runs its BVH importer on Python 3.11, whose ``open()`` rejects the ``'rU'`` mode the
importer passes: ``builtins.open`` is wrapped to drop the ``U`` while importing.
"""

import builtins
import contextlib
import json
import sys

import addon_utils
import bpy


@contextlib.contextmanager
def _open_without_universal_newlines():
    real_open = builtins.open

    def patched(file, mode="r", *args, **kwargs):
        return real_open(file, mode.replace("U", ""), *args, **kwargs)

    builtins.open = patched
    try:
        yield
    finally:
        builtins.open = real_open


def _import(path: str) -> bpy.types.Object:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("io_anim_bvh", default_set=True)
    scene = bpy.context.scene
    scene.frame_start = 1
    scene.frame_end = 1  # the importer only ever extends the range
    with _open_without_universal_newlines():
        result = bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
    if result != {"FINISHED"}:
        raise RuntimeError(f"import_anim.bvh returned {result}")
    armatures = [obj for obj in scene.objects if obj.type == "ARMATURE"]
    if len(armatures) != 1:
        raise RuntimeError(f"expected one armature, got {len(armatures)}")
    return armatures[0]


def _observe(armature: bpy.types.Object) -> dict:
    scene = bpy.context.scene
    action = armature.animation_data.action if armature.animation_data else None
    if action is None:
        raise RuntimeError("the imported armature has no action")
    start, end = action.frame_range
    world = armature.matrix_world
    heights = [(world @ point).z for bone in armature.data.bones for point in (bone.head_local, bone.tail_local)]
    return {
        "joints": len(armature.data.bones),
        "frames": int(round(end - start)) + 1,
        "scene_frames": scene.frame_end - scene.frame_start + 1,
        "fps": scene.render.fps / scene.render.fps_base,
        "height": max(heights) - min(heights),
        "bone_names": [bone.name for bone in armature.data.bones][:3],
    }


def _posed_error(armature: bpy.types.Object, posed: dict) -> float:
    """Largest distance between the expected and Blender's posed joint positions (BVH frame, file units)."""
    bpy.context.scene.frame_set(bpy.context.scene.frame_start + posed["frame"])
    bpy.context.view_layer.update()
    worst = 0.0
    for name, want in zip(posed["names"], posed["positions"], strict=True):
        head = armature.matrix_world @ armature.pose.bones[name].head
        got = (head.x, head.z, -head.y)  # Blender Z-up back to the BVH's Y-up
        worst = max(worst, max(abs(g - w) for g, w in zip(got, want, strict=True)))
    return worst


def main(argv: list[str]) -> None:
    args = argv[argv.index("--") + 1 :] if "--" in argv else []
    if len(args) != 2:
        raise SystemExit(
            "usage: blender -b --python-exit-code 1 --python blender_import_bvh.py -- FILE.bvh EXPECTED.json"
        )
    bvh_path, expected_path = args
    with open(expected_path, encoding="utf-8") as fh:
        expected = json.load(fh)
    armature = _import(bvh_path)
    seen = _observe(armature)
    if "posed" in expected:
        seen["posed_error"] = _posed_error(armature, expected["posed"])
    print("MOTIONCRAFT_BLENDER_RESULT " + json.dumps(seen), flush=True)

    failures = []
    if seen["joints"] != expected["joints"]:
        failures.append(f"bones {seen['joints']} != {expected['joints']}")
    if seen["frames"] != expected["frames"]:
        failures.append(f"action frames {seen['frames']} != {expected['frames']}")
    # Blender 3.4 sets frame_end = frame_start + frames (one past the last key): accept that or exact
    if seen["scene_frames"] not in (expected["frames"], expected["frames"] + 1):
        failures.append(f"scene frame range {seen['scene_frames']} != {expected['frames']} (+1)")
    if abs(seen["fps"] - expected["fps"]) > 1e-3:
        failures.append(f"fps {seen['fps']} != {expected['fps']}")
    tolerance = expected.get("height_tolerance", 0.02) * expected["height"]
    if abs(seen["height"] - expected["height"]) > tolerance:
        failures.append(f"armature height {seen['height']:.4f} != {expected['height']:.4f} +- {tolerance:.4f}")
    if "posed" in expected and not seen["posed_error"] <= expected["posed"].get("tolerance", 1e-3):
        failures.append(f"posed joints differ by up to {seen['posed_error']:.2e} at frame {expected['posed']['frame']}")
    if failures:
        raise RuntimeError("; ".join(failures))


main(sys.argv)
