"""The sample head's inner parts: teeth on a dental arch, tongue, eyeballs and mouth cavity."""

from __future__ import annotations

import numpy as np

from .geometry import MeshData

__all__ = ["build_cavity", "build_eye", "build_parts", "build_teeth", "build_tongue", "uv_sphere"]


def uv_sphere(n_lat: int, n_lon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Unit sphere about +Z (the pole faces forward): points, counts, indices, polar angle."""
    theta = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]
    phi = np.linspace(0.0, 2 * np.pi, n_lon, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    pts = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(
        -1, 3
    )
    pts = np.concatenate([[[0.0, 0.0, 1.0]], pts, [[0.0, 0.0, -1.0]]])
    polar = np.concatenate([[0.0], th.reshape(-1), [np.pi]])
    counts, idx = [], []
    ring = lambda i, j: 1 + i * n_lon + (j % n_lon)  # noqa: E731
    for j in range(n_lon):
        counts.append(3)
        idx.extend([0, ring(0, j), ring(0, j + 1)])
    for i in range(len(theta) - 1):
        for j in range(n_lon):
            counts.append(4)
            idx.extend([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)])
    last = len(pts) - 1
    for j in range(n_lon):
        counts.append(3)
        idx.extend([ring(len(theta) - 1, j), last, ring(len(theta) - 1, j + 1)])
    return pts, np.array(counts), np.array(idx, dtype=np.int64), polar


def _face_centres_polar(counts, idx, polar) -> np.ndarray:
    out, start = [], 0
    for n in counts:
        out.append(polar[idx[start : start + n]].mean())
        start += n
    return np.array(out)


def build_eye(name: str, centre, eyes: dict) -> MeshData:
    """An eyeball with sclera, iris and pupil subsets (angles from the forward axis)."""
    pts, counts, idx, polar = uv_sphere(18, 32)
    pts = pts * eyes["radius"] + np.asarray(centre, float)
    fp = np.degrees(_face_centres_polar(counts, idx, polar))
    faces = np.arange(len(counts))
    subsets = {
        "pupil": faces[fp < eyes["pupil_deg"]],
        "iris": faces[(fp >= eyes["pupil_deg"]) & (fp < eyes["iris_deg"])],
        "sclera": faces[fp >= eyes["iris_deg"]],
    }
    st = np.stack([np.zeros(len(pts)), polar / np.pi], 1)
    return MeshData(name, pts, counts, idx, st, subsets=subsets)


def _rounded_box(size, centre, yaw: float, n: int = 3):
    """A superellipsoid tooth crown: (points, counts, indices)."""
    sp, counts, idx, _ = uv_sphere(n * 2, n * 3)
    # pushing a sphere's coordinates towards +-1 gives a box with rounded edges
    box = np.sign(sp) * np.abs(sp) ** 0.45
    box = box * np.asarray(size, float) * 0.5
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return box @ rot.T + np.asarray(centre, float), counts, idx


def _arch(x: np.ndarray, teeth: dict, inset: float) -> tuple[np.ndarray, np.ndarray]:
    """Dental arch: z and yaw of the tangent at x."""
    hw, depth = teeth["arch_half_width"], teeth["arch_depth"]
    z = teeth["arch_front_z"] - inset - depth * (x / hw) ** 2
    yaw = np.arctan2(2 * depth * x / hw**2, 1.0)
    return z, yaw


def build_teeth(name: str, teeth: dict, upper: bool) -> MeshData:
    """Upper or lower teeth: incisors, canines and premolars set along the arch."""
    widths = [0.85, 0.66, 0.76, 0.7, 0.7] if upper else [0.55, 0.58, 0.68, 0.7, 0.7]
    depths = [0.32, 0.34, 0.5, 0.65, 0.7]
    inset = 0.0 if upper else 0.28
    all_pts, all_counts, all_idx, offset = [], [], [], 0
    count = teeth["count_per_side"]  # the first tooth of each side is a central incisor
    for sign in (1.0, -1.0):
        x = 0.0
        for w, d in zip(widths[: teeth["count_per_side"]], depths):
            cx = sign * (x + 0.5 * w)
            cz, yaw = _arch(np.array(cx), teeth, inset)
            x += w
            height = 1.05 if upper else 0.95
            edge = teeth["upper_edge"] if upper else teeth["lower_edge"] + 0.3
            cy = edge + 0.5 * height if upper else edge - 0.5 * height
            pts, counts, idx = _rounded_box(
                (w * 0.94, height, d), (cx, cy, float(cz) - 0.5 * d), float(yaw)
            )
            all_pts.append(pts)
            all_counts.append(counts)
            all_idx.append(idx + offset)
            offset += len(pts)
    pts = np.concatenate(all_pts)
    st = np.zeros((len(pts), 2))
    mesh = MeshData(name, pts, np.concatenate(all_counts), np.concatenate(all_idx), st)
    if upper:
        sizes = [len(p) for p in all_pts]
        starts = np.concatenate([[0], np.cumsum(sizes)])
        central = np.concatenate([np.arange(starts[i], starts[i + 1]) for i in (0, count)])
        mesh.tags["landmark:upperIncisorEdge"] = np.array([incisor_edge(pts, central)])
    return mesh


def incisor_edge(points: np.ndarray, central: np.ndarray) -> int:
    """Index of the point that best stands for the middle of the central incisors' cutting
    edge (``central``: their point indices): low, in front and near the midline."""
    sel = points[central]
    score = (sel[:, 1] - sel[:, 1].min()) + (sel[:, 2].max() - sel[:, 2]) + np.abs(sel[:, 0])
    return int(central[np.argmin(score)])


def build_tongue(teeth: dict) -> MeshData:
    """A flattened tongue resting on the mouth floor behind the lower incisors."""
    pts, counts, idx, _ = uv_sphere(14, 24)
    front = teeth["arch_front_z"] - 0.65
    radii = np.array([1.9, 0.55, 2.5])
    centre = np.array([0.0, teeth["lower_edge"] - 0.75, front - radii[2]])
    p = pts * radii
    p[:, 1] += 0.25 * (p[:, 0] / radii[0]) ** 2 * (p[:, 1] > 0)  # a shallow midline groove
    p[:, 1] -= 0.12 * np.clip(p[:, 2] / radii[2], 0, 1)  # the tip sits a little lower
    p = p + centre
    return MeshData(
        "Tongue",
        p,
        counts,
        idx,
        np.zeros((len(p), 2)),
        tags={"tip": np.clip((p[:, 2] - centre[2]) / radii[2], 0.0, 1.0)},
    )


def build_cavity(teeth: dict) -> MeshData:
    """The dark inside of the mouth: an ellipsoidal shell, open at the front, facing inwards."""
    pts, counts, idx, polar = uv_sphere(16, 28)
    radii = np.array([2.6, 1.7, 3.3])
    centre = np.array([0.0, teeth["upper_edge"] - 0.2, teeth["arch_front_z"] - 3.0])
    fp = np.degrees(_face_centres_polar(counts, idx, polar))
    keep = fp > 42.0  # no front wall: it would hide the teeth
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    new_counts, new_idx = [], []
    for f in np.flatnonzero(keep):
        poly = idx[start[f] : start[f] + counts[f]]
        new_counts.append(len(poly))
        new_idx.extend(poly[::-1])  # reversed: normals point into the mouth
    used = np.unique(new_idx)
    remap = -np.ones(len(pts), dtype=np.int64)
    remap[used] = np.arange(len(used))
    p = pts[used] * radii + centre
    return MeshData(
        "MouthCavity", p, np.array(new_counts), remap[np.array(new_idx)], np.zeros((len(p), 2))
    )


def build_parts(params: dict) -> dict[str, MeshData]:
    """Every mesh of the sample head at rest, keyed by prim name."""
    from .geometry import build_face

    teeth, eyes = params["teeth"], params["eyes"]
    parts = {
        "Face": build_face(params),
        "UpperTeeth": build_teeth("UpperTeeth", teeth, upper=True),
        "LowerTeeth": build_teeth("LowerTeeth", teeth, upper=False),
        "Tongue": build_tongue(teeth),
        "MouthCavity": build_cavity(teeth),
    }
    for side, centre in sorted(eyes["centres"].items()):
        parts["Eye" + side] = build_eye("Eye" + side, centre, eyes)
    return parts
