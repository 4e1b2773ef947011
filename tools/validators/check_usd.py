"""Opens a .usda written by tessera with Pixar's USD (PyPI usd-core) and checks its content.

Usage: python3 tools/validators/check_usd.py PATH EXPECTED_PRIMS EXPECTED_SAMPLES

Checks that the stage opens, that it has EXPECTED_PRIMS cell prims (Xforms with a Mesh child
of the same name under the default prim), that each cell's translate and orient ops have
EXPECTED_SAMPLES time samples, that at every time code a hidden cell (visibility
"invisible") has scale 0 and a shown one scale 1 or no scale op, that the mesh's
primvars:tessera:attached (when written) is constant and agrees with tessera:attached at
every time code, that every mesh's faces fit its points (at each time sample of a morphing
cell's points), and that the stage metadata (time codes, up axis, metres per unit) is set. Prints one
line of JSON with what it found. Exit status: 0 when every check passes, 1 when one fails,
2 when USD is not installed or the file cannot be opened.
"""
import json
import sys

try:
    from pxr import Usd, UsdGeom
except ImportError as e:  # pragma: no cover - depends on the machine
    print(f"usd-core is not installed (python3 -m pip install usd-core): {e}", file=sys.stderr)
    sys.exit(2)


def main() -> int:
    if len(sys.argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    path, want_prims, want_samples = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    stage = Usd.Stage.Open(path)
    if stage is None:
        print(f"cannot open {path}", file=sys.stderr)
        return 2
    root = stage.GetDefaultPrim()
    problems = []
    cells = []
    for prim in root.GetChildren() if root else []:
        if prim.IsA(UsdGeom.Xform) and any(c.IsA(UsdGeom.Mesh) for c in prim.GetChildren()):
            cells.append(prim)
    if not root:
        problems.append("no default prim")
    if len(cells) != want_prims:
        problems.append(f"{len(cells)} cell prims, expected {want_prims}")
    bad_samples = []
    hidden = 0
    with_primvar = 0
    with_point_samples = 0
    for prim in cells:
        xf = UsdGeom.Xformable(prim)
        ops = {op.GetOpName(): op for op in xf.GetOrderedXformOps()}
        for name in ("xformOp:translate", "xformOp:orient"):
            op = ops.get(name)
            n = op.GetAttr().GetNumTimeSamples() if op else 0
            if n != want_samples:
                bad_samples.append(f"{prim.GetName()} {name}: {n}")
        vis = UsdGeom.Imageable(prim).GetVisibilityAttr()
        if vis and vis.GetNumTimeSamples() > 0:
            hidden += 1
        mesh_prim = [c for c in prim.GetChildren() if c.IsA(UsdGeom.Mesh)][0]
        if mesh_prim.GetName() != prim.GetName():
            problems.append(f"{prim.GetName()}: its mesh is named {mesh_prim.GetName()}")
        codes = range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1)
        scale_op = ops.get("xformOp:scale")
        for t in codes if vis and vis.GetNumTimeSamples() > 0 else []:
            invisible = vis.Get(t) == UsdGeom.Tokens.invisible
            scale = scale_op.Get(t) if scale_op else None
            want = 0.0 if invisible else 1.0
            if scale is None or any(abs(c - want) > 1e-6 for c in scale):
                problems.append(f"{prim.GetName()} at {t}: visibility {vis.Get(t)}, scale {scale}")
                break
        primvar = UsdGeom.PrimvarsAPI(mesh_prim).GetPrimvar("tessera:attached")
        attached = prim.GetAttribute("tessera:attached")
        if primvar and attached:
            with_primvar += 1
            if primvar.GetInterpolation() != UsdGeom.Tokens.constant:
                problems.append(f"{prim.GetName()}: attached primvar is {primvar.GetInterpolation()}")
            for t in codes:
                got = primvar.Get(t)
                if got is None or len(got) != 1 or bool(got[0]) != bool(attached.Get(t)):
                    problems.append(f"{prim.GetName()} at {t}: primvar {got}, attribute {attached.Get(t)}")
                    break
        mesh = UsdGeom.Mesh(mesh_prim)
        counts = mesh.GetFaceVertexCountsAttr().Get()
        indices = mesh.GetFaceVertexIndicesAttr().Get()
        points_attr = mesh.GetPointsAttr()
        # A morphing cell's points are time-sampled: every sample must fit the faces.
        sampled = points_attr.GetTimeSamples()
        if sampled:
            with_point_samples += 1
        for t in sampled or [Usd.TimeCode.Default()]:
            points = points_attr.Get(t)
            if not counts or not points or sum(counts) != len(indices) or max(indices) >= len(points):
                problems.append(f"{prim.GetName()}: inconsistent mesh at {t}")
                break
    if bad_samples:
        problems.append(f"time samples differ from {want_samples}: {bad_samples[:5]}")
    if UsdGeom.GetStageUpAxis(stage) != UsdGeom.Tokens.y:
        problems.append(f"up axis {UsdGeom.GetStageUpAxis(stage)}")
    if UsdGeom.GetStageMetersPerUnit(stage) != 1.0:
        problems.append(f"metersPerUnit {UsdGeom.GetStageMetersPerUnit(stage)}")
    if not stage.HasAuthoredTimeCodeRange():
        problems.append("no time code range")
    print(json.dumps({
        "cells": len(cells),
        "samples": want_samples if not bad_samples else None,
        "with_visibility_samples": hidden,
        "with_attached_primvar": with_primvar,
        "with_point_samples": with_point_samples,
        "start": stage.GetStartTimeCode(),
        "end": stage.GetEndTimeCode(),
        "timeCodesPerSecond": stage.GetTimeCodesPerSecond(),
        "problems": problems,
    }))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
