#!/usr/bin/env python3
"""Reads Houdini JSON geometry (.geo) files the way Houdini's format is documented, and
checks tessera's per-frame points against expected cell poses.

usage: python3 tools/clients/houdini_geo_check.py --expected EXPECTED.json GEO [GEO ...]

One GEO file per sample of EXPECTED.json, in the same order. EXPECTED.json:
  {"samples": [{"frame": 1, "time": 0.0}, ...],
   "cells": [{"name": "cell_00012", "poses": [[tx,ty,tz,qx,qy,qz,qw], ...]}], ...}
where a pose maps the cell's points relative to its rest centroid to world space.

The reader follows the published description of the format (SideFX, "Houdini Geometry
File Format", the JSON form of .bgeo), not tessera's writer: a file is a map written as a
flat [key, value, key, value, ...] list or as a JSON object, anywhere a map appears; an
attribute is [definition, values]; numeric values come as "tuples" (one list per element),
"arrays" (one list per component) or "rawpagedata" (pages of `pagesize` elements, packed
by "packing" subvectors, with "constantpageflags" marking pages stored once); string
attributes are a "strings" table with "indices" stored like numeric values.

Checks at each sample: the point count is the number of cells; P (float 3, type info
"point") is each named cell's pivot within 1e-4 m; orient (float 4, "quaternion", x y z w)
its rotation within 0.01 degrees; the detail attribute `frame` is the sample's frame. Prints
one JSON report and exits 0 when every check holds, 1 otherwise, 2 on a usage error or a
file that is not Houdini JSON geometry.
"""

import argparse
import json
import math
import sys

POSITION_TOL_M = 1e-4
ROTATION_TOL_DEG = 0.01


class FormatError(Exception):
    pass


def as_map(value):
    """A map of the format: a JSON object, or a flat list of alternating keys and values."""
    if isinstance(value, dict):
        return value
    if isinstance(value, list) and len(value) % 2 == 0:
        keys = value[0::2]
        if all(isinstance(k, str) for k in keys):
            return dict(zip(keys, value[1::2]))
    raise FormatError(f"expected a map, found {str(value)[:80]}")


def unpack_pages(raw, tuple_size, count, packing, pagesize, constant_flags):
    """Elements of a "rawpagedata" array: the tuple is split into subvectors of the sizes in
    `packing`; each page of `pagesize` elements stores each subvector either once (constant
    flag set) or once per element, subvector after subvector."""
    packing = packing or [tuple_size]
    if sum(packing) != tuple_size:
        raise FormatError(f"packing {packing} does not add up to the tuple size {tuple_size}")
    out = [[0.0] * tuple_size for _ in range(count)]
    pos = 0
    pages = (count + pagesize - 1) // pagesize if count else 0
    for page in range(pages):
        first = page * pagesize
        n = min(pagesize, count - first)
        offset = 0
        for s, size in enumerate(packing):
            flags = constant_flags[s] if constant_flags and s < len(constant_flags) else []
            constant = page < len(flags) and bool(flags[page])
            if constant:
                values = raw[pos:pos + size]
                pos += size
                for e in range(n):
                    out[first + e][offset:offset + size] = values
            else:
                for e in range(n):
                    out[first + e][offset:offset + size] = raw[pos:pos + size]
                    pos += size
            offset += size
    if pos != len(raw):
        raise FormatError(f"rawpagedata holds {len(raw)} values, the pages use {pos}")
    return out


def numeric_elements(values, count):
    """The `count` tuples of a numeric value block ("tuples", "arrays" or "rawpagedata")."""
    v = as_map(values)
    size = int(v.get("size", 1))
    if "tuples" in v:
        tuples = [list(t) if isinstance(t, list) else [t] for t in v["tuples"]]
    elif "arrays" in v:
        arrays = v["arrays"]
        if len(arrays) != size:
            raise FormatError(f"{len(arrays)} component arrays for tuple size {size}")
        tuples = [list(t) for t in zip(*arrays)] if arrays else []
    elif "rawpagedata" in v:
        tuples = unpack_pages(v["rawpagedata"], size, count, v.get("packing"),
                              int(v.get("pagesize", 1024)), v.get("constantpageflags"))
    else:
        raise FormatError(f"no tuples, arrays or rawpagedata in {sorted(v)}")
    if len(tuples) != count:
        raise FormatError(f"{len(tuples)} elements where {count} were declared")
    return size, tuples


def read_attributes(block, count):
    """name -> {"type", "typeinfo", "size", "values"} for one attribute class."""
    result = {}
    for attribute in block or []:
        if not isinstance(attribute, list) or len(attribute) != 2:
            raise FormatError("an attribute must be [definition, values]")
        definition, values = as_map(attribute[0]), as_map(attribute[1])
        name = definition.get("name")
        kind = definition.get("type")
        options = as_map(definition.get("options", {}) or {})
        typeinfo = None
        if "type" in options:
            typeinfo = as_map(options["type"]).get("value")
        if kind == "numeric":
            size, tuples = numeric_elements(values["values"], count)
        elif kind == "string":
            strings = values.get("strings", [])
            size, indices = numeric_elements(values["indices"], count)
            tuples = [[strings[int(i)] if 0 <= int(i) < len(strings) else None for i in t]
                      for t in indices]
        else:
            continue  # other kinds (index pairs, arrays of arrays) are not needed here
        result[name] = {"type": kind, "typeinfo": typeinfo, "size": size, "values": tuples}
    return result


def read_geo(path):
    with open(path, "r", encoding="utf-8") as f:
        top = as_map(json.load(f))
    if "fileversion" not in top:
        raise FormatError("no fileversion: not Houdini JSON geometry")
    points = int(top.get("pointcount", 0))
    attributes = as_map(top.get("attributes", []) or [])
    return {
        "fileversion": top["fileversion"],
        "pointcount": points,
        "point": read_attributes(attributes.get("pointattributes"), points),
        "detail": read_attributes(attributes.get("globalattributes"), 1),
    }


def angle_deg(q, e):
    """The angle between two rotations given as (x, y, z, w) unit quaternions."""
    nq = math.sqrt(sum(c * c for c in q)) or 1.0
    ne = math.sqrt(sum(c * c for c in e)) or 1.0
    dot = abs(sum(a * b for a, b in zip(q, e))) / (nq * ne)
    return math.degrees(2.0 * math.acos(min(1.0, dot)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--expected", required=True)
    parser.add_argument("geo", nargs="+")
    args = parser.parse_args()
    try:
        with open(args.expected, "r", encoding="utf-8") as f:
            expected = json.load(f)
    except (OSError, ValueError) as e:
        print(f"houdini_geo_check: cannot read {args.expected}: {e}", file=sys.stderr)
        return 2
    samples = expected["samples"]
    if len(args.geo) != len(samples):
        print(f"houdini_geo_check: {len(args.geo)} files for {len(samples)} samples",
              file=sys.stderr)
        return 2
    hidden = {(h[0], h[1]) for h in expected.get("hidden", [])}
    failures = []
    worst_pos, worst_rot = 0.0, 0.0

    def fail(line):
        if len(failures) < 10:
            failures.append(line)
        report["failure_count"] += 1

    report = {"files": len(args.geo), "failure_count": 0}
    for si, path in enumerate(args.geo):
        try:
            geo = read_geo(path)
        except (OSError, ValueError, FormatError, KeyError, TypeError) as e:
            print(f"houdini_geo_check: {path}: {e}", file=sys.stderr)
            return 2
        where = f"{path} (frame {samples[si]['frame']})"
        if geo["pointcount"] != len(expected["cells"]):
            fail(f"{where}: {geo['pointcount']} points for {len(expected['cells'])} cells")
        attrs = geo["point"]
        for name, size, info in (("P", 3, "point"), ("orient", 4, "quaternion"), ("name", 1, None)):
            a = attrs.get(name)
            if a is None:
                fail(f"{where}: no point attribute {name}")
            elif a["size"] != size or (info and a["typeinfo"] != info):
                fail(f"{where}: {name} is size {a['size']}, type info {a['typeinfo']}")
        frame = geo["detail"].get("frame")
        if frame is None or int(frame["values"][0][0]) != int(samples[si]["frame"]):
            fail(f"{where}: detail frame {frame and frame['values'][0]}")
        if any(k not in attrs for k in ("P", "orient", "name")):
            continue
        index = {t[0]: i for i, t in enumerate(attrs["name"]["values"])}
        for cell in expected["cells"]:
            i = index.get(cell["name"])
            if i is None:
                fail(f"{where}: no point named {cell['name']}")
                continue
            if (cell["name"], si) in hidden:
                continue
            e = cell["poses"][si]
            p = attrs["P"]["values"][i]
            q = attrs["orient"]["values"][i]
            dp = math.dist(p, e[:3])
            dr = angle_deg(q, e[3:])
            worst_pos, worst_rot = max(worst_pos, dp), max(worst_rot, dr)
            if not (dp <= POSITION_TOL_M and dr <= ROTATION_TOL_DEG):
                fail(f"{where}: {cell['name']} off by {dp} m, {dr} deg")
    report.update({"worst_position_m": worst_pos, "worst_rotation_deg": worst_rot,
                   "failures": failures})
    print(json.dumps(report))
    return 1 if report["failure_count"] else 0


if __name__ == "__main__":
    sys.exit(main())
