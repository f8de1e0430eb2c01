"""`diviseme head landmarks` and `head check` on dense heads, and the refusal of one past the limit.

The sample head's face is split into triangles and each triangle into four (a new point
at the middle of every edge, its blend shape offsets and skin the mean of the edge's
ends), two to three times: 225,000 to 900,000 points as dense as a scanned face, saved as
.usdc layers over the sample head. Each run is a fresh `diviseme` process, timed from
start to exit, its peak memory read from the kernel. The last case is a head of ten
million points (the face's points repeated), which `head landmarks` must refuse before
searching, naming the limit (`diviseme.heads.landmarks.MAX_POINTS`). Targets: within
30 s and 1.5 GB each.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HEAD = ROOT / "sample_stages" / "head" / "head.usdc"
FACE = "/Head/Geom/Face"
TARGET_S = 30.0
TARGET_MB = 1536.0
LEVELS = (2, 3)
HUGE_POINTS = 10_000_000


def _triangles(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Each polygon as a fan of triangles."""
    starts = np.cumsum(counts) - counts
    tris = []
    for k in range(1, counts.max() - 1):
        has = counts > k + 1
        s = starts[has]
        tris.append(np.stack([indices[s], indices[s + k], indices[s + k + 1]], axis=1))
    return np.concatenate(tris)


def _split(tris: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(edges as point pairs, the 4 triangles of each) for a 1-to-4 split; new points from n."""
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    mid = n + inverse.reshape(3, -1).T  # the new point of edges (0 1), (1 2), (2 0)
    a, b, c = tris.T
    ab, bc, ca = mid.T
    new = np.concatenate([np.stack(x, axis=1) for x in
                          ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return unique, new


def dense_head(path: Path, levels: int) -> int:
    """Write a .usdc layer over the sample head whose face is split ``levels`` times."""
    from pxr import Sdf, Usd, Vt

    import diviseme  # noqa: F401  (registers the schema)

    stage = Usd.Stage.Open(str(HEAD))
    face = stage.GetPrimAtPath(FACE)
    points = np.asarray(face.GetAttribute("points").Get(), dtype=np.float64)
    tris = _triangles(np.asarray(face.GetAttribute("faceVertexCounts").Get()),
                      np.asarray(face.GetAttribute("faceVertexIndices").Get()))
    joints = np.asarray(face.GetAttribute("primvars:skel:jointIndices").Get()).reshape(-1, 3)
    weights = np.asarray(face.GetAttribute("primvars:skel:jointWeights").Get()).reshape(-1, 3)
    targets = face.GetRelationship("skel:blendShapeTargets").GetTargets()
    shapes = {}
    for target in targets:
        shape = stage.GetPrimAtPath(target)
        dense = np.zeros((len(points), 3))
        idx = np.asarray(shape.GetAttribute("pointIndices").Get() or range(len(points)))
        dense[idx] = np.asarray(shape.GetAttribute("offsets").Get())
        shapes[target] = dense
    for _ in range(levels):
        edges, tris = _split(tris, len(points))
        points = np.concatenate([points, points[edges].mean(axis=1)])
        joints = np.concatenate([joints, joints[edges[:, 0]]])
        weights = np.concatenate([weights, weights[edges[:, 0]]])
        shapes = {t: np.concatenate([d, d[edges].mean(axis=1)]) for t, d in shapes.items()}
    layer = Sdf.Layer.CreateNew(str(path))
    layer.subLayerPaths.append(str(HEAD))
    source = Sdf.Layer.FindOrOpen(str(HEAD))
    for key in ("metersPerUnit", "upAxis", "defaultPrim"):
        layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    over = Usd.Stage.Open(layer)
    over.SetEditTarget(layer)
    prim = over.GetPrimAtPath(FACE)
    prim.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    prim.GetAttribute("faceVertexCounts").Set(Vt.IntArray.FromNumpy(
        np.full(len(tris), 3, dtype=np.int32)))
    prim.GetAttribute("faceVertexIndices").Set(Vt.IntArray.FromNumpy(
        tris.astype(np.int32).ravel()))
    prim.GetAttribute("primvars:skel:jointIndices").Set(Vt.IntArray.FromNumpy(
        joints.astype(np.int32).ravel()))
    prim.GetAttribute("primvars:skel:jointWeights").Set(Vt.FloatArray.FromNumpy(
        weights.astype(np.float32).ravel()))
    for name in ("normals", "primvars:st", "primvars:st:indices"):
        prim.GetAttribute(name).Block()  # per-vertex and per-corner values of the coarse face
    for target, dense in shapes.items():
        moved = np.flatnonzero(np.abs(dense).max(axis=1) > 0)
        shape = over.GetPrimAtPath(target)
        shape.GetAttribute("pointIndices").Set(Vt.IntArray.FromNumpy(moved.astype(np.int32)))
        shape.GetAttribute("offsets").Set(Vt.Vec3fArray.FromNumpy(
            dense[moved].astype(np.float32)))
        shape.GetAttribute("normalOffsets").Block()
    layer.Save()
    return len(points)


def huge_head(path: Path, count: int = HUGE_POINTS) -> int:
    """A .usdc layer over the sample head whose face has ``count`` points (its own, repeated)."""
    from pxr import Sdf, Usd, Vt

    import diviseme  # noqa: F401

    stage = Usd.Stage.Open(str(HEAD))
    face = stage.GetPrimAtPath(FACE)
    points = np.asarray(face.GetAttribute("points").Get())
    many = np.resize(points, (count, 3)).astype(np.float32)
    skin = {name: np.resize(np.asarray(face.GetAttribute(name).Get()).reshape(-1, 3),
                            (count, 3)).ravel()
            for name in ("primvars:skel:jointIndices", "primvars:skel:jointWeights")}
    layer = Sdf.Layer.CreateNew(str(path))
    layer.subLayerPaths.append(str(HEAD))
    source = Sdf.Layer.FindOrOpen(str(HEAD))
    for key in ("metersPerUnit", "upAxis", "defaultPrim"):
        layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    over = Usd.Stage.Open(layer)
    over.SetEditTarget(layer)
    prim = over.GetPrimAtPath(FACE)
    prim.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(many))
    prim.GetAttribute("primvars:skel:jointIndices").Set(Vt.IntArray.FromNumpy(
        skin["primvars:skel:jointIndices"].astype(np.int32)))
    prim.GetAttribute("primvars:skel:jointWeights").Set(Vt.FloatArray.FromNumpy(
        skin["primvars:skel:jointWeights"].astype(np.float32)))
    prim.GetAttribute("normals").Block()
    layer.Save()
    return count


#: One `diviseme` command in a fresh interpreter that reports its own peak memory (kB) and
#: CPU seconds. The peak is VmHWM, which exec resets: ru_maxrss keeps the forking parent's.
_CHILD = ("import re, resource, sys\n"
          "from diviseme.console import main\n"
          "code = main(sys.argv[1:])\n"
          "use = resource.getrusage(resource.RUSAGE_SELF)\n"
          "status = open('/proc/self/status').read()\n"
          "peak = int(re.search(r'VmHWM:\\s+(\\d+)', status).group(1))\n"
          "print('peak-kb', peak, use.ru_utime + use.ru_stime, file=sys.stderr)\n"
          "sys.exit(code)\n")


def run(argv: list[str]) -> tuple[int, float, float, float, str]:
    """(exit status, seconds, CPU seconds, peak MB, its error line) of one `diviseme` process."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", _CHILD, *argv], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    lines = done.stderr.strip().splitlines()
    use = next((x.split()[1:] for x in lines if x.startswith("peak-kb ")), ["0", "0"])
    said = [x for x in lines if not x.startswith("peak-kb ")]
    return done.returncode, seconds, float(use[1]), float(use[0]) / 1024.0, \
        said[-1] if said else ""


def main() -> dict:
    figures: dict = {"target_s": TARGET_S, "target_mb": TARGET_MB}
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        cases = [(f"split{levels}", dense_head, levels) for levels in LEVELS]
        cases.append(("huge", huge_head, HUGE_POINTS))
        for name, build, arg in cases:
            head = folder / f"{name}.usdc"
            points = build(head, arg)
            out = folder / f"{name}.landmarks.usda"
            rc, seconds, cpu, peak, line = run(["head", "landmarks", str(head), "-o", str(out),
                                                "-q"])
            within = seconds <= TARGET_S and peak <= TARGET_MB
            figures[name] = {"points": points, "exit": rc, "landmarks_s": round(seconds, 2),
                             "landmarks_cpu_s": round(cpu, 2), "peak_mb": round(peak),
                             "within_target": within}
            what = "refused" if rc else "found"
            print(f"large head: {points:,} points: head landmarks {what} in {seconds:.1f} s "
                  f"({cpu:.1f} s of CPU), peak {peak:.0f} MB (targets {TARGET_S:g} s, "
                  f"{TARGET_MB:g} MB)" + (f": {line}" if rc else ""))
            if name == "huge":
                rc, seconds, cpu, peak, _ = run(["head", "check", str(head), "-q"])
                figures["huge"]["check"] = {"exit": rc, "s": round(seconds, 2),
                                            "cpu_s": round(cpu, 2), "peak_mb": round(peak)}
                print(f"large head: {points:,} points: head check in {seconds:.1f} s "
                      f"({cpu:.1f} s of CPU), peak {peak:.0f} MB, exit {rc}")
    return figures


if __name__ == "__main__":
    main()
