"""Pixar's usd-core as the independent side of crates/groom/tests/usd_core.rs.

  python check.py read FILE...   print, as JSON, what usd-core reads from each file's linear
                                 BasisCurves prims (depth-first, as preload reads them)
  python check.py write DIR      write BasisCurves files with usd-core (DIR/pxr.usdc,
                                 DIR/pxr.usda, DIR/pxr.usdz) and print, as JSON, what they hold
  python check.py samples FILE   print, as JSON, the stage's timing and every time sample of each
                                 BasisCurves prim's points
  python check.py resave IN OUT  open the layer IN with usd-core and export it as OUT (a crate
                                 file of usd-core's own crate version, compressed arrays)

JSON numbers are Python floats (exact f64, shortest repr); f32 values are widened exactly.
"""
import json
import os
import sys

from pxr import Gf, Sdf, Usd, UsdGeom, UsdUtils, Vt

REST = "preload:restPoints"
PINNED = "preload:pinned"


def prim_data(prim):
    curves = UsdGeom.BasisCurves(prim)
    api = UsdGeom.PrimvarsAPI(prim)
    out = {
        "path": str(prim.GetPath()),
        "type": curves.GetTypeAttr().Get(),
        "counts": [int(n) for n in curves.GetCurveVertexCountsAttr().Get()],
        "points": [[float(c) for c in p] for p in curves.GetPointsAttr().Get()],
        "point_type": str(curves.GetPointsAttr().GetTypeName()),
    }
    widths = curves.GetWidthsAttr().Get()
    out["widths"] = None if widths is None else [float(w) for w in widths]
    out["widths_interpolation"] = curves.GetWidthsInterpolation()
    primvars = {}
    for pv in api.GetPrimvars():
        name = pv.GetPrimvarName()
        value = pv.ComputeFlattened()
        if value is None:
            continue
        if name == REST:
            out["rest_type"] = str(pv.GetTypeName())
            out["rest_points"] = [[float(c) for c in p] for p in value]
        elif name == PINNED:
            out["pinned_type"] = str(pv.GetTypeName())
            out["pinned"] = [bool(b) for b in value]
        elif str(pv.GetTypeName()) in ("float[]", "double[]"):
            primvars[name] = [float(x) for x in value]
    out["primvars"] = primvars
    # Every point3d[] primvar and attribute by full name (rest points written under other
    # names), with its customData.
    others = {}
    for attr in prim.GetAttributes():
        if str(attr.GetTypeName()) == "point3d[]":
            others[attr.GetName()] = {
                "values": [[float(c) for c in p] for p in attr.Get()],
                "custom_data": dict(attr.GetCustomData()),
            }
    out["point3d"] = others
    return out


def read(paths):
    result = []
    for path in paths:
        stage = Usd.Stage.Open(path)
        if stage is None:
            raise SystemExit(f"usd-core cannot open {path}")
        prims = [
            p for p in stage.Traverse()
            if p.IsA(UsdGeom.BasisCurves)
        ]
        result.append({
            "file": path,
            "up_axis": UsdGeom.GetStageUpAxis(stage),
            "meters_per_unit": UsdGeom.GetStageMetersPerUnit(stage),
            "prims": [prim_data(p) for p in prims],
        })
    json.dump(result, sys.stdout)


def author(stage):
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    UsdGeom.Xform.Define(stage, "/Groom")
    for k, name in enumerate(["Scalp", "Fringe"]):
        curves = UsdGeom.BasisCurves.Define(stage, f"/Groom/{name}")
        curves.CreateTypeAttr(UsdGeom.Tokens.linear)
        counts = [3, 4] if k == 0 else [5]
        points, rest, widths, pinned, clump = [], [], [], [], []
        for c, n in enumerate(counts):
            for i in range(n):
                p = (0.5 * c + 0.1 * k, 1.0 + 0.3 * i, 0.05 * i * i)
                points.append(p)
                # rest points off the f32 grid: only a double array holds them
                rest.append((p[0] + 1e-9, p[1] - 0.1 / 3.0, p[2] + 1.0 / 3.0))
                widths.append(0.01 * (1.0 - 0.1 * i))
                pinned.append(i == 0)
                clump.append(i / (n - 1))
        curves.CreateCurveVertexCountsAttr(Vt.IntArray(counts))
        curves.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points]))
        curves.CreateWidthsAttr(Vt.FloatArray(widths))
        curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        api = UsdGeom.PrimvarsAPI(curves)
        api.CreatePrimvar(REST, Sdf.ValueTypeNames.Point3dArray, UsdGeom.Tokens.vertex).Set(
            Vt.Vec3dArray([Gf.Vec3d(*p) for p in rest]))
        api.CreatePrimvar(PINNED, Sdf.ValueTypeNames.BoolArray, UsdGeom.Tokens.vertex).Set(
            Vt.BoolArray(pinned))
        # an indexed primvar, as exporters write them
        values = sorted(set(clump))
        pv = api.CreatePrimvar("clump", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
        pv.Set(Vt.FloatArray(values))
        pv.SetIndices(Vt.IntArray([values.index(x) for x in clump]))
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Groom"))


def write(folder):
    os.makedirs(folder, exist_ok=True)
    files = []
    for ext in ("usdc", "usda"):
        path = os.path.join(folder, f"pxr.{ext}")
        stage = Usd.Stage.CreateNew(path)
        author(stage)
        stage.GetRootLayer().Save()
        files.append(path)
    package = os.path.join(folder, "pxr.usdz")
    if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(files[0]), package):
        raise SystemExit("usd-core could not package pxr.usdz")
    files.append(package)
    read(files)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "samples":
        stage = Usd.Stage.Open(sys.argv[2])
        out = {
            "tcps": stage.GetTimeCodesPerSecond(),
            "start": stage.GetStartTimeCode(),
            "end": stage.GetEndTimeCode(),
            "prims": [],
        }
        for prim in stage.Traverse():
            if prim.GetTypeName() == "BasisCurves":
                attr = UsdGeom.BasisCurves(prim).GetPointsAttr()
                out["prims"].append(
                    {
                        "path": str(prim.GetPath()),
                        "times": list(attr.GetTimeSamples()),
                        "frames": [
                            [[float(c) for c in p] for p in attr.Get(t)]
                            for t in attr.GetTimeSamples()
                        ],
                    }
                )
        json.dump(out, sys.stdout)
    elif len(sys.argv) >= 3 and sys.argv[1] == "read":
        read(sys.argv[2:])
    elif len(sys.argv) == 3 and sys.argv[1] == "write":
        write(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "resave":
        layer = Sdf.Layer.FindOrOpen(sys.argv[2])
        if layer is None or not layer.Export(sys.argv[3]):
            raise SystemExit(f"usd-core cannot resave {sys.argv[2]}")
        json.dump({"resaved": sys.argv[3]}, sys.stdout)
    else:
        raise SystemExit(__doc__)
