"""Imports tessera exports into Blender (bpy) with default options and checks what arrives.

Usage:
    BPY_PYTHON tools/clients/blender_check.py [--by-hand] --expected EXPECTED.json [--gltf FILE.glb] [--usd FILE.usda]

--by-hand first does what the README tells a Blender user to set by hand, and the report
lists it under "set_by_hand": the scene's frame rate to the file's before the import (the
glTF importer keys at time * the scene's rate; neither importer reads the file's rate) and,
for a glTF, the frame range to the imported keys after it.

BPY_PYTHON is a Python that can `import bpy` (the `bpy` wheel from PyPI, e.g. the venv
target/clients/bpy that scripts/test.sh makes), or Blender itself: `blender -b --python-exit-code 1
--python tools/clients/blender_check.py -- --expected ...`.

EXPECTED.json:

    {"fps": 60.0, "first_frame": 1, "last_frame": 80,
     "samples": [{"frame": 1, "time": 0.0}, {"frame": 40, "time": 0.65}, ...],
     "cells": [{"name": "cell_00012", "poses": [[tx, ty, tz, qx, qy, qz, qw], ...]}]}

A pose (one per sample) maps the cell's mesh-local points (relative to its rest centroid) to
world space in tessera's frame: metres, right-handed, +Y up. "frame" is the USD time code and
"time" the glTF animation time in seconds.

For each file, in a fresh empty scene (`read_factory_settings(use_empty=True)`), the file is
imported with the importer's DEFAULT options and timed; then the script checks that

- every expected cell name is the name of an object, or of a bone where the file is a
  skinned layout (one joint per cell: the importer makes armatures, and the cells bones);
- the scene's frame rate (render.fps / render.fps_base) equals "fps";
- the scene's frame range [frame_start, frame_end] covers the Blender frames of all samples;
- at each sample, each cell object's world matrix, with the importer's axis conversion
  undone, equals the expected pose within --tol-m metres and --tol-deg degrees;
- for each entry of the optional "volumes" ([{"name", "sample", "volume"}]: a morphing
  cell's shape), the cell's evaluated mesh at that sample (shape keys, mesh caches applied)
  has that volume within a relative 1e-3.

Where each sample lands in Blender, as Blender 5.2's importers do it (measured):

- USD (`wm.usd_import`): the Blender frame is the USD time code itself, whatever the scene's
  fps and the stage's timeCodesPerSecond (the Transform Cache constraint reads time code =
  frame). The importer does not change the scene fps; with set_frame_range (default on) it
  sets frame_start/frame_end to the stage's start/end time codes.
- glTF (`import_scene.gltf`): keyframes are inserted at frame = time * scene fps, the fps
  that the scene has at import time (no offset, whatever frame_start is); the importer sets
  neither fps nor frame range. Times that fall between frames are evaluated with subframes.

Axis conversion (Blender is Z up; a tessera point (x, y, z) is (x, -z, y) in Blender; C below
is that rotation, +90 degrees about X):

- USD: C is applied once, on the root object(s) (the imported default prim gets a +90 degree X
  rotation); mesh data stays in the file's Y-up frame. So pose = C^-1 * world.
- glTF: C is baked into every node transform and into the mesh vertices. So pose =
  C^-1 * world * C.

When a name is missing, the poses are still checked where the cell can be found another way
(reported as "matched_by_prim_path": a USD object whose Transform Cache reads
/cells/cell_00012; "matched_as_bones": a pose bone of that name in a skinned layout), so
that a naming failure does not hide the pose results; the name check still fails.

A cell whose world matrix has (near) zero scale is treated as hidden at that sample (that is
how hidden cells are written: glTF STEP scale 0, and it is what Blender shows); only its
position is compared and the report counts it in "hidden_samples".

Prints one JSON object on stdout: per file {"import_seconds", "objects", "fps",
"frame_start", "frame_end", "missing_names" (first few), "worst_position_m",
"worst_rotation_deg", "failures" (first 10 lines), ...}. Exit status: 0 when every check of
every file passes, 1 when one fails, 2 on a usage error or when bpy cannot be imported.
"""

import argparse
import json
import math
import os
import sys
import time

try:
    import bpy  # Blender as a Python module
    from mathutils import Matrix, Quaternion, Vector
except ImportError as e:  # pragma: no cover - depends on the machine
    print(
        "blender_check.py: cannot import bpy (%s).\n"
        "Run it with a Python that has Blender's module, e.g.\n"
        "    target/clients/bpy/bin/python tools/clients/blender_check.py ...\n"
        "(a venv where `pip install bpy` worked: the wheel needs the CPython version it was\n"
        "built for, 3.13 for bpy 5.2), or with Blender itself:\n"
        "    blender -b --python-exit-code 1 --python tools/clients/blender_check.py -- ..."
        % e,
        file=sys.stderr,
    )
    sys.exit(2)

VOLUME_TOL = 1e-3  # relative, for the optional volumes
MAX_FAILURES = 10
MAX_MISSING = 10
# Tessera (Y up) to Blender (Z up): (x, y, z) -> (x, -z, y), a +90 degree rotation about X.
C = Matrix(((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, -1.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
C_INV = C.inverted()


def parse_args(argv):
    p = argparse.ArgumentParser(
        prog="blender_check.py",
        description="Import tessera's glTF / USD exports into Blender and check them.",
    )
    p.add_argument("--expected", required=True, help="EXPECTED.json (see the module docstring)")
    p.add_argument("--gltf", help="a .glb/.gltf to import with import_scene.gltf")
    p.add_argument("--usd", help="a .usd/.usda/.usdc/.usdz to import with wm.usd_import")
    p.add_argument("--tol-m", type=float, default=1e-4, help="position tolerance, metres (1e-4)")
    p.add_argument("--tol-deg", type=float, default=0.01, help="rotation tolerance, degrees (0.01)")
    p.add_argument(
        "--by-hand",
        action="store_true",
        help="do what the README tells a Blender user to set by hand: the scene's frame rate"
        " to the file's before importing, and for a glTF the frame range to its animation's"
        " keys after",
    )
    args = p.parse_args(argv)
    if not args.gltf and not args.usd:
        p.error("give --gltf FILE and/or --usd FILE")
    return args


def script_argv():
    """Arguments after `--` when run inside Blender, else sys.argv[1:]."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1:]
    return sys.argv[1:]


def usage_error(msg):
    print("blender_check.py: " + msg, file=sys.stderr)
    sys.stderr.flush()
    os._exit(2)


class Expected:
    def __init__(self, path):
        try:
            with open(path) as f:
                d = json.load(f)
        except (OSError, ValueError) as e:
            usage_error("cannot read %s: %s" % (path, e))
        try:
            self.fps = float(d["fps"])
            self.first_frame = d.get("first_frame")
            self.last_frame = d.get("last_frame")
            self.samples = [(float(s["frame"]), float(s["time"])) for s in d["samples"]]
            self.cells = []
            for c in d["cells"]:
                poses = [[float(x) for x in pose] for pose in c["poses"]]
                if len(poses) != len(self.samples) or any(len(q) != 7 for q in poses):
                    raise ValueError(
                        "cell %s: %d poses of 7 numbers expected, one per sample"
                        % (c.get("name"), len(self.samples))
                    )
                self.cells.append((str(c["name"]), poses))
        except (KeyError, TypeError, ValueError) as e:
            usage_error("%s is not a valid EXPECTED.json: %r" % (path, e))
        if not self.samples:
            usage_error("%s has no samples" % path)
        # (name, sample index) pairs: cells hidden, and cells not attached, at a sample.
        self.hidden = {(str(h[0]), int(h[1])) for h in d.get("hidden", [])}
        self.released = {(str(r[0]), int(r[1])) for r in d.get("released", [])}
        self.has_states = "released" in d
        # Optional: the volume of a cell's mesh at a sample (a morphing cell's shape).
        self.volumes = [
            (str(v["name"]), int(v["sample"]), float(v["volume"])) for v in d.get("volumes", [])
        ]


def fresh_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def prim_path_index():
    """Objects by the last element of the USD prim path they read (Transform Cache constraint
    or Mesh Sequence Cache modifier), where that differs from the object's name."""
    out = {}
    for ob in bpy.data.objects:
        paths = [c.object_path for c in ob.constraints if c.type == "TRANSFORM_CACHE"]
        paths += [m.object_path for m in ob.modifiers if m.type == "MESH_SEQUENCE_CACHE"]
        for p in paths:
            leaf = p.rstrip("/").rsplit("/", 1)[-1]
            if leaf and leaf != ob.name:
                out.setdefault(leaf, ob)
    return out


class Bone:
    """A cell found as a pose bone (skinned layout): its deform matrix, applied to the rest
    centroid, stands in for an object's world matrix."""

    def __init__(self, arm, name):
        self.arm, self.name = arm, name

    def world(self, depsgraph):
        arm = self.arm.evaluated_get(depsgraph)
        pb = arm.pose.bones[self.name]
        rest = arm.matrix_world @ pb.bone.matrix_local
        deform = arm.matrix_world @ pb.matrix @ pb.bone.matrix_local.inverted() @ arm.matrix_world.inverted()
        # The world matrix that an object at the rest head, unrotated at rest, would have.
        return deform @ Matrix.Translation(rest.translation)


def bone_index():
    out = {}
    for ob in bpy.data.objects:
        if ob.type == "ARMATURE":
            for b in ob.data.bones:
                out.setdefault(b.name, Bone(ob, b.name))
    return out


def world_matrix(target, depsgraph):
    if isinstance(target, Bone):
        return target.world(depsgraph)
    return target.evaluated_get(depsgraph).matrix_world.copy()


def attached_value(ob, depsgraph):
    """The value of the mesh attribute `tessera:attached` (a USD primvar, which the importer
    plays with a Mesh Sequence Cache modifier) on the evaluated object, or None."""
    if isinstance(ob, Bone) or ob.type != "MESH":
        return None
    mesh = ob.evaluated_get(depsgraph).data
    attr = mesh.attributes.get("tessera:attached")
    if attr is None or len(attr.data) == 0:
        return None
    return bool(attr.data[0].value)


def scene_fps(scene):
    return scene.render.fps / scene.render.fps_base


def rotation_error_deg(q_got, q_want):
    """Angle of the rotation between two unit quaternions, degrees (sign-insensitive)."""
    d = q_want.conjugated() @ q_got
    v = math.sqrt(d.x * d.x + d.y * d.y + d.z * d.z)
    return math.degrees(2.0 * math.atan2(v, abs(d.w)))


def check_file(kind, path, exp, tol_m, tol_deg, manual):
    rep = {"file": os.path.abspath(path), "importer": kind}
    failures = []

    def fail(msg):
        if len(failures) < MAX_FAILURES:
            failures.append(msg)
        rep["failure_count"] = rep.get("failure_count", 0) + 1

    if not os.path.isfile(path):
        rep.update(failures=["file not found: %s" % path], failure_count=1)
        return rep, False

    fresh_scene()
    scene = bpy.context.scene
    by_hand = []
    if manual:
        # The frame rate, set before the import: the glTF importer keys at time * fps.
        scene.render.fps = max(1, round(exp.fps))
        scene.render.fps_base = scene.render.fps / exp.fps
        by_hand.append("frame rate %g before import" % exp.fps)
    t0 = time.perf_counter()
    try:
        if kind == "gltf":
            result = bpy.ops.import_scene.gltf(filepath=path)
        else:
            result = bpy.ops.wm.usd_import(filepath=path)
    except Exception as e:  # the operators raise RuntimeError with the importer's report
        result = {"CANCELLED"}
        fail("import failed: %s" % str(e).strip().splitlines()[-1][:300])
    rep["import_seconds"] = round(time.perf_counter() - t0, 3)
    rep["import_result"] = sorted(result)
    rep["objects"] = len(bpy.data.objects)
    fps = scene_fps(scene)
    rep["fps"] = fps
    rep["imported_frame_range"] = [scene.frame_start, scene.frame_end]
    if "FINISHED" not in result:
        fail("importer returned %s" % sorted(result))
    if manual and kind == "gltf":
        # The frame range, set to the imported animation's keys (the importer keys at
        # time * fps from frame 0 and leaves the range at 1-250).
        ranges = [a.frame_range for a in bpy.data.actions]
        if ranges:
            first = math.floor(min(r[0] for r in ranges))
            last = math.ceil(max(r[1] for r in ranges))
            scene.frame_start, scene.frame_end = first, last
            by_hand.append("frame range %d-%d, the animation's keys" % (first, last))
        else:
            fail("the import made no action to take the frame range from")
    rep["set_by_hand"] = by_hand
    rep["frame_start"] = scene.frame_start
    rep["frame_end"] = scene.frame_end

    # Names.
    objects = {}
    missing = []
    for name, _ in exp.cells:
        ob = bpy.data.objects.get(name)
        if ob is None:
            missing.append(name)
        else:
            objects[name] = ob
    # A skinned layout (one joint per cell): the cells are bones of the armatures.
    bones = bone_index()
    if missing and bones and all(name in bones for name in missing):
        for name in missing:
            objects[name] = bones[name]
        rep["cells_as_bones"] = len(missing)
        missing = []
    rep["missing_names"] = missing[:MAX_MISSING]
    rep["missing_count"] = len(missing)
    if missing:
        some = sorted(o.name for o in bpy.data.objects)[:3]
        fail(
            "%d of %d expected cell names are not objects (e.g. %s); objects are named like %s"
            % (len(missing), len(exp.cells), missing[0], some)
        )
        # So that the poses are still checked: find the missing cells by the USD prim path
        # their cache constraint / modifier reads (/cells/cell_00012 for a merged Xform).
        by_path = prim_path_index()
        found = 0
        for name in missing:
            ob = by_path.get(name)
            if ob is not None:
                objects[name] = ob
                found += 1
        if found:
            rep["matched_by_prim_path"] = found
        # A skinned layout (one joint per cell): find the cells as pose bones.
        bones = bone_index()
        found = 0
        for name in missing:
            if name not in objects and name in bones:
                objects[name] = bones[name]
                found += 1
        if found:
            rep["matched_as_bones"] = found

    # Frame rate.
    if abs(fps - exp.fps) > 1e-6 * max(1.0, exp.fps):
        fail("scene fps is %g, expected %g" % (fps, exp.fps))

    # Where each sample lands.
    if kind == "usd":
        frames = [f for f, _ in exp.samples]
        rep["frame_mapping"] = "blender frame = USD time code"
        rep["axis_conversion"] = "C on the root object; mesh data Y up: pose = C^-1 * world"
    else:
        frames = [t * fps for _, t in exp.samples]
        rep["frame_mapping"] = "blender frame = time * scene fps (%g), no offset" % fps
        rep["axis_conversion"] = "baked into transforms and vertices: pose = C^-1 * world * C"
    rep["sample_frames"] = [round(f, 4) for f in frames]
    lo, hi = min(frames), max(frames)
    if scene.frame_start > lo + 1e-6 or scene.frame_end < hi - 1e-6:
        fail(
            "scene frame range %d-%d does not cover the samples' frames %g-%g"
            % (scene.frame_start, scene.frame_end, lo, hi)
        )

    # Poses.
    worst_p = 0.0
    worst_r = 0.0
    worst_p_at = worst_r_at = None
    hidden = 0
    bad_poses = 0
    for k, frame in enumerate(frames):
        whole = math.floor(frame + 1e-9)
        sub = frame - whole
        if sub < 1e-6:
            sub = 0.0
        scene.frame_set(int(whole), subframe=sub)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for name, poses in exp.cells:
            ob = objects.get(name)
            if ob is None:
                continue
            world = world_matrix(ob, depsgraph)
            m = C_INV @ world if kind == "usd" else C_INV @ world @ C
            loc, rot, scale = m.decompose()
            want = poses[k]
            t_want = Vector(want[0:3])
            q_want = Quaternion((want[6], want[3], want[4], want[5])).normalized()
            dp = (loc - t_want).length
            if dp > worst_p:
                worst_p, worst_p_at = dp, (name, exp.samples[k][0])
            where = "%s at sample %d (frame %g, time %g; blender frame %.4g)" % (
                name, k, exp.samples[k][0], exp.samples[k][1], frame)
            smax = max(abs(s) for s in scale)
            want_hidden = (name, k) in exp.hidden
            if want_hidden or smax < 1e-6:
                hidden += 1
                if want_hidden != (smax < 1e-6):
                    bad_poses += 1
                    fail("%s: world scale %.3g where the cell is %s" % (
                        where, smax, "hidden" if want_hidden else "shown"))
                continue
            dr = rotation_error_deg(rot, q_want)
            if dr > worst_r:
                worst_r, worst_r_at = dr, (name, exp.samples[k][0])
            problems = []
            if dp > tol_m:
                problems.append("position off by %.3g m (got %s, want %s)" % (
                    dp, [round(x, 6) for x in loc], [round(x, 6) for x in t_want]))
            if dr > tol_deg:
                problems.append("rotation off by %.4g deg" % dr)
            if any(abs(s - 1.0) > 1e-4 for s in scale):
                problems.append("scale %s" % [round(s, 5) for s in scale])
            if kind == "usd" and exp.has_states:
                attached = attached_value(ob, depsgraph)
                if attached is None:
                    problems.append("no animated `tessera:attached` attribute on its mesh")
                elif attached != ((name, k) not in exp.released):
                    problems.append("tessera:attached is %s" % attached)
                else:
                    rep["attached_checked"] = rep.get("attached_checked", 0) + 1
            if problems:
                bad_poses += 1
                fail("%s: %s" % (where, "; ".join(problems)))
    # Volumes: each listed cell's evaluated mesh (shape keys or mesh caches applied) at its
    # sample's frame; volume does not change under the axis conversion or the pose.
    worst_v = 0.0
    checked_v = 0
    for k, frame in enumerate(frames):
        wanted = [(n, v) for n, s, v in exp.volumes if s == k]
        if not wanted:
            continue
        whole = math.floor(frame + 1e-9)
        sub = frame - whole
        scene.frame_set(int(whole), subframe=sub if sub >= 1e-6 else 0.0)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for name, want in wanted:
            ob = bpy.data.objects.get(name)
            mesh_ob = ob if ob is not None and ob.type == "MESH" else None
            if mesh_ob is None and ob is not None:
                mesh_ob = next((c for c in ob.children_recursive if c.type == "MESH"), None)
            if mesh_ob is None:
                fail("%s: no mesh object for its volume" % name)
                continue
            evaluated = mesh_ob.evaluated_get(depsgraph)
            mesh = evaluated.to_mesh()
            mesh.calc_loop_triangles()
            v = 0.0
            for tri in mesh.loop_triangles:
                a, b, c = (mesh.vertices[i].co for i in tri.vertices)
                v += a.dot(b.cross(c)) / 6.0
            evaluated.to_mesh_clear()
            rel = abs(v - want) / abs(want)
            worst_v = max(worst_v, rel)
            checked_v += 1
            if not rel <= VOLUME_TOL:
                fail("%s at sample %d: volume %.6g, expected %.6g" % (name, k, v, want))
    if exp.volumes:
        rep["volumes_checked"] = checked_v
        rep["worst_volume_relative"] = worst_v
    rep["checked_samples"] = len(objects) * len(frames)
    rep["hidden_samples"] = hidden
    rep["bad_poses"] = bad_poses
    rep["worst_position_m"] = worst_p
    rep["worst_position_at"] = worst_p_at
    rep["worst_rotation_deg"] = worst_r
    rep["worst_rotation_at"] = worst_r_at
    rep["failures"] = failures
    rep.setdefault("failure_count", 0)
    return rep, rep["failure_count"] == 0


def main():
    args = parse_args(script_argv())
    exp = Expected(args.expected)
    # The importers print progress on stdout (the USD importer from C++): send fd 1 to stderr
    # while they run, so that stdout carries only the report.
    sys.stdout.flush()
    report_fd = os.dup(1)
    os.dup2(2, 1)
    report = {
        "blender": bpy.app.version_string,
        "expected": os.path.abspath(args.expected),
        "cells": len(exp.cells),
        "samples": len(exp.samples),
        "tolerance": {"m": args.tol_m, "deg": args.tol_deg},
    }
    ok = True
    for kind, path in (("gltf", args.gltf), ("usd", args.usd)):
        if path:
            rep, good = check_file(kind, path, exp, args.tol_m, args.tol_deg, args.by_hand)
            report[kind] = rep
            ok = ok and good
    report["ok"] = ok
    sys.stdout.flush()
    with os.fdopen(report_fd, "w") as out:
        out.write(json.dumps(report, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    code = main()
    # os._exit skips bpy's teardown at exit, slow for big scenes (the report is written).
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
