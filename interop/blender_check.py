"""Import diviseme's shots into Blender (bpy) and check that Blender plays what USD says.

Runs in its own environment with Blender as a Python module (.venv-blender, made by
make interop). For each OUT/<name>/expected.json written by interop/expected.py it
imports the shot with Blender's USD importer and checks: the frame range and frame rate;
every imported shape key's value equals the stage's weight for that mesh and token at
every frame (to 1e-4); every animated joint turns away from its rest pose by the stage's
angle at every frame (to 0.05 degrees); and, where the shot has mouth landmarks, a small
Cycles render at the widest open vowel differs from one at the tightest bilabial in the
mouth region and hardly elsewhere. For each OUT/<name>/head.json (a baked head) it
imports the head alone and checks each mesh's shape keys and material and the armature's
bones at the skeleton's bind positions. Prints one line a check; exit status 1 if any
fails.

    .venv-blender/bin/python interop/blender_check.py out/interop
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view

WEIGHT_TOL = 1e-4
ANGLE_TOL_DEG = 0.05
BIND_TOL = 1e-5  # in the skeleton's units
RENDER = (160, 120)


def _object(prim_path: str):
    name = prim_path.rsplit("/", 1)[-1]
    return bpy.data.objects.get(name)


def check_timing(exp: dict) -> list[str]:
    sc = bpy.context.scene
    fps = sc.render.fps / sc.render.fps_base
    bad = []
    if (sc.frame_start, sc.frame_end) != (exp["start"], exp["end"]):
        bad.append(f"frame range {sc.frame_start}-{sc.frame_end}, stage {exp['start']}-{exp['end']}")
    if abs(fps - exp["fps"]) > 1e-6:
        bad.append(f"fps {fps}, stage {exp['fps']}")
    return bad


def check_weights(exp: dict) -> tuple[list[str], int]:
    sc = bpy.context.scene
    bad, compared = [], 0
    meshes = []
    for path, mesh in exp["meshes"].items():
        ob = _object(path)
        keys = ob.data.shape_keys.key_blocks if ob is not None and ob.data.shape_keys else None
        if keys is None:
            bad.append(f"{path}: no object with shape keys in Blender")
            continue
        missing = [t for t in mesh["tokens"] if t not in keys]
        if missing:
            bad.append(f"{path}: shape keys missing in Blender: {missing[:5]}")
            continue
        meshes.append((path, keys, mesh))
    for i, frame in enumerate(exp["frames"]):
        sc.frame_set(frame)
        for path, keys, mesh in meshes:
            got = np.array([keys[t].value for t in mesh["tokens"]])
            want = np.array(mesh["weights"][i])
            compared += len(got)
            worst = int(np.argmax(np.abs(got - want)))
            if abs(got[worst] - want[worst]) > WEIGHT_TOL:
                bad.append(f"{path} frame {frame}: {mesh['tokens'][worst]} is {got[worst]:.6f} "
                           f"in Blender, {want[worst]:.6f} on the stage")
    return bad, compared


def check_joints(exp: dict) -> tuple[list[str], int]:
    sc = bpy.context.scene
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    bad, compared = [], 0
    if exp["joints"] and not armatures:
        return ["no armature imported"], 0
    for i, frame in enumerate(exp["frames"]):
        sc.frame_set(frame)
        for joint, angles in exp["joints"].items():
            bone = joint.rsplit("/", 1)[-1]
            pose = next((a.pose.bones[bone] for a in armatures if bone in a.pose.bones), None)
            if pose is None:
                bad.append(f"joint {joint}: no bone {bone!r} in Blender")
                continue
            q = pose.matrix_basis.to_quaternion()
            got = math.degrees(2.0 * math.acos(min(1.0, abs(q.w))))
            compared += 1
            if abs(got - angles[i]) > ANGLE_TOL_DEG:
                bad.append(f"joint {joint} frame {frame}: turned {got:.3f} deg in Blender, "
                           f"{angles[i]:.3f} on the stage")
    return bad, compared


def _render(frame: int, target: Path) -> np.ndarray:
    sc = bpy.context.scene
    sc.frame_set(frame)
    sc.render.filepath = str(target)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(target))
    w, h = image.size
    px = np.array(image.pixels[:], dtype=np.float32).reshape(h, w, 4)[::-1, :, :3]
    bpy.data.images.remove(image)
    return px


def check_render(exp: dict, folder: Path) -> list[str]:
    info = exp["render"]
    sc = bpy.context.scene
    cams = [o for o in bpy.data.objects if o.type == "CAMERA"]
    if not cams:
        return ["no camera imported to render through"]
    sc.camera = cams[0]
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = 8
    sc.render.resolution_x, sc.render.resolution_y = RENDER
    sc.render.resolution_percentage = 100
    sc.render.image_settings.file_format = "PNG"
    if sc.world is None:
        sc.world = bpy.data.worlds.new("World")
    sc.world.color = (0.6, 0.6, 0.6)
    if not [o for o in bpy.data.objects if o.type == "LIGHT"]:
        light = bpy.data.objects.new("Key", bpy.data.lights.new("Key", "SUN"))
        light.data.energy = 3.0
        sc.collection.objects.link(light)
        light.rotation_euler = sc.camera.rotation_euler
    opened = _render(info["open"]["frame"], folder / "blender-open.png")
    closed = _render(info["bilabial"]["frame"], folder / "blender-bilabial.png")
    sc.frame_set(exp["start"])
    ob = _object(info["mesh"])
    if ob is None:
        return [f"{info['mesh']}: no such object in Blender to find the mouth on"]
    pts = [world_to_camera_view(sc, sc.camera, ob.matrix_world @ ob.data.vertices[i].co)
           for i in info["landmarks"].values()]
    xs = [p.x * RENDER[0] for p in pts]
    ys = [(1.0 - p.y) * RENDER[1] for p in pts]
    pad = 0.25 * (max(xs) - min(xs))
    x0, x1 = int(max(0, min(xs) - pad)), int(min(RENDER[0], max(xs) + pad + 1))
    y0, y1 = int(max(0, min(ys) - pad)), int(min(RENDER[1], max(ys) + pad + 1))
    diff = np.abs(opened - closed).mean(axis=2)
    inside = diff[y0:y1, x0:x1]
    mask = np.ones_like(diff, dtype=bool)
    mask[y0:y1, x0:x1] = False
    mouth, rest = float(inside.mean()) if inside.size else 0.0, float(diff[mask].mean())
    print(f"  render: mouth region {x0}-{x1} x {y0}-{y1} px differs by {mouth:.4f}, the rest "
          f"by {rest:.4f} (/{info['open']['phoneme']}/ frame {info['open']['frame']} vs "
          f"/{info['bilabial']['phoneme']}/ frame {info['bilabial']['frame']})")
    if not inside.size or mouth < 0.01 or mouth < 3.0 * rest:
        return [f"renders at the open vowel and the bilabial do not differ in the mouth "
                f"(mouth {mouth:.4f}, elsewhere {rest:.4f})"]
    return []


def check(expected_file: Path) -> list[str]:
    exp = json.loads(expected_file.read_text())
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.wm.usd_import(filepath=exp["shot"])
    if "FINISHED" not in result:
        return [f"Blender could not import {exp['shot']}"]
    name = expected_file.parent.name
    failures = check_timing(exp)
    bad, n_weights = check_weights(exp)
    failures += bad
    bad, n_joints = check_joints(exp)
    failures += bad
    print(f"{name}: frames {exp['start']}-{exp['end']} at {exp['fps']:g} fps; {n_weights} "
          f"shape-key values and {n_joints} joint rotations compared")
    if exp.get("render"):
        failures += check_render(exp, expected_file.parent)
    return failures


def check_head(expected_file: Path) -> list[str]:
    """A head asset imports with its shape keys, materials and armature (its bones at the
    bind positions, compared as distances between joints in the skeleton's space)."""
    exp = json.loads(expected_file.read_text())
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if "FINISHED" not in bpy.ops.wm.usd_import(filepath=exp["head"]):
        return [f"Blender could not import {exp['head']}"]
    bad, keys = [], 0
    for path, mesh in exp["meshes"].items():
        ob = _object(path)
        if ob is None:
            bad.append(f"{path}: no object in Blender")
            continue
        blocks = ob.data.shape_keys.key_blocks if ob.data.shape_keys else {}
        missing = [t for t in mesh["shape_keys"] if t not in blocks]
        if missing:
            bad.append(f"{path}: shape keys missing in Blender: {missing[:5]}")
        keys += len(mesh["shape_keys"]) - len(missing)
        materials = [m.name for m in ob.data.materials if m is not None]
        if mesh["material"] and mesh["material"] not in materials:
            bad.append(f"{path}: material {mesh['material']} not on it in Blender ({materials})")
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    if not armatures:
        return bad + ["no armature imported"]
    arm = armatures[0]
    names = [j.rsplit("/", 1)[-1] for j in exp["joints"]]
    if sorted(b.name for b in arm.data.bones) != sorted(names):
        bad.append(f"bones {sorted(b.name for b in arm.data.bones)}, joints {sorted(names)}")
        return bad
    at = np.array([list(arm.data.bones[n].head_local) for n in names])  # armature space
    gaps = np.linalg.norm(at[:, None] - at[None], axis=2)
    worst = float(np.abs(gaps - np.array(exp["bind_gaps"])).max())
    if worst > BIND_TOL:
        bad.append(f"bone positions differ from the bind transforms by up to {worst:.6f} "
                   "skeleton units")
    print(f"{expected_file.parent.name}: {keys} shape keys on {len(exp['meshes'])} meshes, "
          f"{len(names)} bones at their bind positions (worst {worst:.2e} skeleton units), "
          f"materials checked")
    return bad


def main(argv: list[str]) -> int:
    folder = Path(argv[0] if argv else "out/interop")
    files = sorted(folder.glob("*/expected.json"))
    heads = sorted(folder.glob("*/head.json"))
    if not files:
        print(f"interop: no expectations under {folder}; run interop/expected.py first",
              file=sys.stderr)
        return 1
    failed = 0
    for f in files:
        failures = check(f)
        for line in failures[:10]:
            print(f"  FAIL {line}")
        if len(failures) > 10:
            print(f"  ... and {len(failures) - 10} more")
        failed += bool(failures)
    print(f"interop: Blender {bpy.app.version_string}: {len(files) - failed} of {len(files)} "
          "shots play as the stage says")
    heads_failed = 0
    for f in heads:
        failures = check_head(f)
        for line in failures[:10]:
            print(f"  FAIL {line}")
        heads_failed += bool(failures)
    if heads:
        print(f"interop: {len(heads) - heads_failed} of {len(heads)} baked heads import with "
              "their shape keys, materials and armature")
    return 1 if failed or heads_failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]))
