#!/usr/bin/env python3
"""Reference occupancy labels for the YCB test meshes, from trimesh (embree ray test) and libigl.

For humans, not run by CI. It produced assets/reference/ycb_occupancy.npz, which the Rust test
crates/geometry/tests/occupancy_reference.rs checks shapegrasp's occupancy against.

Set up (once):
    python3 -m venv /tmp/occ-venv
    /tmp/occ-venv/bin/pip install numpy trimesh embreex rtree libigl
Run (from the repository root; the YCB folder defaults to ../shared/assets/ycb_16k_ply):
    /tmp/occ-venv/bin/python tools/reference/ycb_occupancy.py [YCB_DIR] [OUT.npz]

Points: N = 100,000 per object, uniform in the mesh's bounding box padded by 10 % of its extent on
every side (in the mesh's own frame, metres). They are not stored: they come from a counter-based
generator that the Rust test re-implements bit for bit (`reference_points` there):
    u_k = (splitmix64(SEED + (k + 1) * 0x9E3779B97F4A7C15) >> 11) * 2^-53,  k = 3 i + axis
    p_i[axis] = float32(lo[axis] + u_k * (hi[axis] - lo[axis])),   lo = min - 0.1 ext, hi = max + 0.1 ext
(all in float64 until the final cast; min/max over all vertices of the file).

Stored arrays (np.savez_compressed): for each object stem S,
    S_igl:         np.packbits(igl.fast_winding_number(V, F, P) > 0.5)
    S_trimesh_xor: np.packbits(trimesh_labels ^ igl_labels), trimesh_labels from
                   trimesh.Trimesh.contains (embree rays when available); stored as the difference
                   because the two nearly always agree, so it compresses to almost nothing
and the scalars `n_points`, `seed`, `padding`, plus `engine` (the trimesh ray engine used).
Unpack with np.unpackbits(a)[:n_points].astype(bool).
"""
import json
import pathlib
import sys
import time

import igl
import numpy as np
import trimesh

N_POINTS = 100_000
SEED = 2023
PADDING = 0.1

GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def splitmix64(z):
    z = z.copy()
    z ^= z >> np.uint64(30)
    z *= np.uint64(0xBF58476D1CE4E5B9)
    z ^= z >> np.uint64(27)
    z *= np.uint64(0x94D049BB133111EB)
    z ^= z >> np.uint64(31)
    return z


def reference_points(vertices, n=N_POINTS, seed=SEED, padding=PADDING):
    vmin = vertices.min(axis=0).astype(np.float64)
    vmax = vertices.max(axis=0).astype(np.float64)
    ext = vmax - vmin
    lo = vmin - padding * ext
    hi = vmax + padding * ext
    with np.errstate(over="ignore"):
        k = np.arange(3 * n, dtype=np.uint64)
        z = np.uint64(seed) + (k + np.uint64(1)) * GOLDEN
        u = (splitmix64(z) >> np.uint64(11)).astype(np.float64) * 2.0**-53
    u = u.reshape(n, 3)
    return (lo + u * (hi - lo)).astype(np.float32)


def main():
    ycb = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/assets/ycb_16k_ply")
    out = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else "assets/reference/ycb_occupancy.npz")
    arrays = {"n_points": np.int64(N_POINTS), "seed": np.int64(SEED), "padding": np.float64(PADDING)}
    engine = "embree" if trimesh.ray.has_embree else "triangle"
    arrays["engine"] = np.array(engine)
    timings = {}
    for path in sorted(ycb.glob("*.ply")):
        mesh = trimesh.load(path, process=False)
        v32 = np.asarray(mesh.vertices, dtype=np.float32)
        pts = reference_points(v32).astype(np.float64)
        t0 = time.perf_counter()
        tm = mesh.contains(pts)
        t1 = time.perf_counter()
        wn = igl.fast_winding_number(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), pts)
        t2 = time.perf_counter()
        ig = wn > 0.5
        arrays[f"{path.stem}_trimesh_xor"] = np.packbits(tm ^ ig)
        arrays[f"{path.stem}_igl"] = np.packbits(ig)
        timings[path.stem] = {"trimesh_s": t1 - t0, "igl_s": t2 - t1, "agree": float((tm == ig).mean()),
                              "inside": float(tm.mean()), "watertight": bool(mesh.is_watertight)}
        print(path.stem, json.dumps(timings[path.stem]), flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **arrays)
    print("wrote", out, out.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
