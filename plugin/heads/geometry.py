"""The sample head's rest geometry: a sculpted signed-distance skull ray-cast into a grid mesh."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MeshData", "build_face", "face_frame", "sdf"]


@dataclass
class MeshData:
    """One mesh: points (N, 3), polygons, vertex UVs and named per-vertex tags."""

    name: str
    points: np.ndarray
    counts: np.ndarray
    indices: np.ndarray
    st: np.ndarray | None = None
    tags: dict[str, np.ndarray] = field(default_factory=dict)
    subsets: dict[str, np.ndarray] = field(default_factory=dict)  # name -> face indices
    st_face_varying: bool = False  # st holds one value a face corner, not a point

    def triangles(self) -> np.ndarray:
        """Fan triangulation of the polygons, (T, 3)."""
        tris, start = [], 0
        for n in self.counts:
            poly = self.indices[start : start + n]
            tris.extend((poly[0], poly[k], poly[k + 1]) for k in range(1, n - 1))
            start += n
        return np.array(tris, dtype=np.int64)


def _ellipsoid(p: np.ndarray, centre, radii) -> np.ndarray:
    q = (p - np.asarray(centre, float)) / np.asarray(radii, float)
    k0 = np.linalg.norm(q, axis=-1)
    k1 = np.linalg.norm(q / np.asarray(radii, float), axis=-1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-9)


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    return -_smin(-a, -b, k)


def _cone(p: np.ndarray, a, b, radii) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    r = radii[0] + (radii[1] - radii[0]) * t
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1) - r


def sdf(p: np.ndarray, skull: dict) -> np.ndarray:
    """Signed distance (cm, approximate) of the head without lips or eyelids."""
    d = None
    for e in skull["ellipsoids"]:
        de = _ellipsoid(p, e["centre"], e["radii"])
        d = de if d is None else _smin(d, de, skull["smooth"])
    neck = skull["neck"]
    cx, cz = neck["centre_xz"]
    zc = cz + neck["lean"] * p[..., 1]
    rx, rz = neck["radii_xz"]
    radial = np.sqrt(((p[..., 0] - cx) / rx) ** 2 + ((p[..., 2] - zc) / rz) ** 2)
    dn = (radial - 1.0) * min(rx, rz)
    dn = np.maximum(dn, p[..., 1] - neck["top"])
    d = _smin(d, dn, 2.0 * skull["smooth"])
    ears = skull["ears"]
    for e in ears["ellipsoids"]:
        d = _smin(d, _ellipsoid(p, e["centre"], e["radii"]), ears["smooth"])
    nose = skull["nose"]
    br = nose["bridge"]
    dn = _cone(p, br["from"], br["to"], br["radius"])
    for e in nose["ellipsoids"]:
        dn = _smin(dn, _ellipsoid(p, e["centre"], e["radii"]), nose["smooth"])
    d = _smin(d, dn, nose["smooth"])
    sockets = skull["sockets"]
    for e in sockets["ellipsoids"]:
        d = _smax(d, -_ellipsoid(p, e["centre"], e["radii"]), sockets["smooth"])
    return np.maximum(d, -p[..., 1])  # the neck is cut at y = 0


def _angles(spec: list, mirror: bool) -> np.ndarray:
    """Grid angles (radians) from [[from_deg, to_deg, spacing_deg], ...]."""
    out: list[float] = []
    for lo, hi, step in spec:
        n = max(1, int(round((hi - lo) / step)))
        seg = np.linspace(lo, hi, n + 1)
        out.extend(seg[1:] if out else seg)
    a = np.radians(np.array(out))
    if mirror:  # symmetric about the midline so a column sits exactly on x = 0
        a = np.concatenate([-a[:0:-1], a])
    return a


def _raycast(centre: np.ndarray, dirs: np.ndarray, skull: dict) -> np.ndarray:
    """Distance along each ray to the first outside crossing of the skull surface."""
    ts = np.arange(0.0, 32.0, 0.2)
    samples = sdf(centre + dirs[:, None, :] * ts[None, :, None], skull)
    outside = samples > 0
    first = np.argmax(outside, axis=1)
    lo, hi = ts[np.maximum(first - 1, 0)], ts[first]
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        out = sdf(centre + dirs * mid[:, None], skull) > 0
        hi = np.where(out, mid, hi)
        lo = np.where(out, lo, mid)
    return 0.5 * (lo + hi)


def face_frame(params: dict) -> dict:
    """Row and column angles, the mouth row and corner columns of the face grid."""
    grid = params["grid"]
    rows = _angles(grid["rows_deg"], mirror=False)
    cols = _angles(grid["columns_deg"], mirror=True)
    centre = np.asarray(grid["ray_centre"], float)
    mouth = params["mouth"]
    zf = 10.3  # approximate front of the lips, only to find the mouth row and corners
    v_m = np.arctan2(mouth["slit_height"] - centre[1], zf - centre[2])
    u_c = np.arctan2(mouth["corner_x"], zf - 1.2 - centre[2])
    row_m = int(np.argmin(np.abs(rows - v_m)))
    mid = len(cols) // 2
    corner = int(np.argmin(np.abs(cols[mid:] - u_c)))
    return {
        "rows": rows,
        "cols": cols,
        "centre": centre,
        "row_m": row_m,
        "col_mid": mid,
        "corner": corner,
    }


def _bell(x: np.ndarray) -> np.ndarray:
    return np.where(np.abs(x) < 1.0, np.cos(0.5 * np.pi * np.clip(x, -1, 1)) ** 2, 0.0)


def _lip_shape(s: np.ndarray, h: np.ndarray, mouth: dict) -> np.ndarray:
    """Outward lip fullness (cm) at relative width s and height h above the slit (cm)."""
    inside = np.clip(1.0 - s**2, 0.0, 1.0)
    up, lo = mouth["upper_lip"], mouth["lower_lip"]
    # a cupid's bow: the upper vermilion is highest a little off the midline
    hu = (
        up["height"]
        * (0.25 + 0.75 * inside**0.6)
        * (1.0 + 0.12 * np.exp(-(((np.abs(s) - 0.22) / 0.12) ** 2)))
    )
    hl = lo["height"] * (0.25 + 0.75 * inside**0.5)
    tu = up["thickness"] * (0.15 + 0.85 * inside**0.7)
    tl = lo["thickness"] * (0.15 + 0.85 * inside**0.7)
    upper = tu * (0.55 + 0.45 * _bell((h / hu - 0.35) / 0.65)) * _bell(h / (1.45 * hu) * 0.999)
    lower = tl * (0.55 + 0.45 * _bell((-h / hl - 0.4) / 0.6)) * _bell(-h / (1.45 * hl) * 0.999)
    fold = -mouth["labiomental_depth"] * inside * _bell((-h - 1.6 * hl) / 0.5)
    philtrum = -0.06 * _bell(s * 3.2) * _bell((h - 1.7 * hu) / (0.8 * hu))
    return np.where(h >= 0, upper, lower) + np.where(h < 0, fold, philtrum)


def vermilion(s: np.ndarray, h: np.ndarray, mouth: dict) -> np.ndarray:
    """0..1: how much of the red of the lips a point at (s, h) carries (for the texture)."""
    inside = np.clip(1.0 - s**2, 0.0, 1.0)
    hu = (
        mouth["upper_lip"]["height"]
        * (0.25 + 0.75 * inside**0.6)
        * (1.0 + 0.12 * np.exp(-(((np.abs(s) - 0.22) / 0.12) ** 2)))
    )
    hl = mouth["lower_lip"]["height"] * (0.25 + 0.75 * inside**0.5)
    edge = np.where(h >= 0, h / hu, -h / hl)
    width = np.clip(1.0 - np.abs(s) / 1.12, 0.0, 1.0)
    return np.clip((1.05 - edge) / 0.12, 0.0, 1.0) * np.clip(width / 0.06, 0.0, 1.0)


def build_face(params: dict) -> MeshData:
    """The face/head mesh with a mouth slit, inner lips and eyelids around the eyeballs."""
    fr = face_frame(params)
    rows, cols, centre = fr["rows"], fr["cols"], fr["centre"]
    nr, nc = len(rows), len(cols)
    vv, uu = np.meshgrid(rows, cols, indexing="ij")
    dirs = np.stack([np.sin(uu) * np.cos(vv), np.sin(vv), np.cos(uu) * np.cos(vv)], -1).reshape(
        -1, 3
    )
    dist = _raycast(centre, dirs, params["skull"])
    grid = centre + dirs * dist[:, None]

    mouth = params["mouth"]
    row_m, mid, corner = fr["row_m"], fr["col_mid"], fr["corner"]
    r_m = float(dist.reshape(nr, nc)[row_m, mid])
    u_c = cols[mid + corner]
    s = (uu / u_c).reshape(-1)
    h = ((vv - rows[row_m]) * r_m).reshape(-1)
    near = np.abs(s) < 1.6
    grid[near] += dirs[near] * _lip_shape(s[near], h[near], mouth)[:, None]
    # a constant-elevation row curls up towards the corners (they sit further back):
    # level the mouth line, corners a touch lower, fading out over the lips and cheeks
    g3 = grid.reshape(nr, nc, 3)
    s_col = cols / u_c
    y_slit = g3[row_m, :, 1]
    dy = (y_slit[mid] - 0.06 * np.minimum(s_col**2, 1.0) - y_slit) * _bell(s_col / 2.2)
    g3[:, :, 1] += dy[None, :] * _bell(h.reshape(nr, nc) / 2.4)
    grid = g3.reshape(-1, 3)

    # the slit: interior columns of the mouth row get a second (lower) copy
    jl, jr = mid - corner, mid + corner
    slit_cols = np.arange(jl + 1, jr)
    gid = np.arange(nr * nc).reshape(nr, nc)
    points = [grid]
    lower_copy = nr * nc + np.arange(len(slit_cols))
    points.append(grid[gid[row_m, slit_cols]])
    n = nr * nc + len(slit_cols)
    side = np.where(
        vv.reshape(-1) > rows[row_m], 1.0, np.where(vv.reshape(-1) < rows[row_m], -1.0, 0.0)
    )
    side[gid[row_m, slit_cols]] = 1.0
    side = np.concatenate([side, -np.ones(len(slit_cols))])
    s_all = np.concatenate([s, s[gid[row_m, slit_cols]]])
    h_all = np.concatenate([h, np.zeros(len(slit_cols))])
    pts = np.concatenate(points)

    # rest aperture: margins parted by rest_aperture at the centre, nothing at the corners
    inside = np.clip(1.0 - s_all**2, 0.0, 1.0)
    gap = 0.5 * mouth["rest_aperture"] * np.sqrt(inside)
    fall = np.clip(1.0 - np.abs(h_all) / 1.4, 0.0, 1.0) ** 2
    pts[:, 1] += side * gap * fall * (np.abs(s_all) < 1)

    # inner lips: strips of rows curling back into the mouth from each margin
    k_rows, step = mouth["inner_rows"], mouth["inner_step"]
    strips = {}
    extra = []
    strip_side, strip_depth = [], []
    for lip, margin, sgn in (("upper", gid[row_m, slit_cols], 1.0), ("lower", lower_copy, -1.0)):
        ids = np.zeros((k_rows + 1, len(slit_cols)), dtype=np.int64)
        ids[0] = margin
        m = pts[margin]
        inward = -np.stack(
            [np.sin(cols[slit_cols]), np.zeros(len(slit_cols)), np.cos(cols[slit_cols])], -1
        )
        taper = np.sqrt(np.clip(1.0 - (cols[slit_cols] / u_c) ** 2, 0.0, 1.0))
        for k in range(1, k_rows + 1):
            d = step * k * taper
            p = (
                m
                + inward * d[:, None]
                + np.array([0.0, sgn, 0.0]) * (0.35 * d * (k / k_rows))[:, None]
            )
            ids[k] = n + np.arange(len(slit_cols))
            n += len(slit_cols)
            extra.append(p)
            strip_side.append(np.full(len(slit_cols), sgn))
            strip_depth.append(np.full(len(slit_cols), k / k_rows))
        strips[lip] = ids
    pts = np.concatenate([pts] + extra)
    side = np.concatenate([side] + strip_side)
    s_all = np.concatenate(
        [s_all] + [s_all[strips["upper"][0]]] * k_rows + [s_all[strips["lower"][0]]] * k_rows
    )
    depth = np.concatenate([np.zeros(len(h_all))] + strip_depth)
    h_all = np.concatenate([h_all, np.zeros(len(pts) - len(h_all))])

    # polygons: the grid (lower copies below the slit), the pole cap, the two strips
    def top(r: int, j: int) -> int:
        if r == row_m and jl < j < jr:
            return int(lower_copy[j - jl - 1])
        return int(gid[r, j])

    counts, indices = [], []
    for i in range(nr - 1):
        for j in range(nc - 1):
            counts.append(4)
            indices.extend([gid[i, j], gid[i, j + 1], top(i + 1, j + 1), top(i + 1, j)])
    pole = len(pts)
    pts = np.concatenate(
        [
            pts,
            (
                centre
                + np.array([0.0, 1.0, 0.0])
                * _raycast(centre, np.array([[0.0, 1.0, 0.0]]), params["skull"])[0]
            )[None],
        ]
    )
    side = np.append(side, 0.0)
    s_all = np.append(s_all, 9.0)
    h_all = np.append(h_all, 99.0)
    depth = np.append(depth, 0.0)
    for j in range(nc - 1):
        counts.append(3)
        indices.extend([gid[nr - 1, j], gid[nr - 1, j + 1], pole])
    for lip in ("upper", "lower"):
        ids = strips[lip]
        for k in range(k_rows):
            # columns jl and jr are the shared corners: strips close onto them as triangles
            row_a = np.concatenate([[gid[row_m, jl]], ids[k], [gid[row_m, jr]]])
            row_b = np.concatenate([[gid[row_m, jl]], ids[k + 1], [gid[row_m, jr]]])
            for j in range(len(row_a) - 1):
                if lip == "upper":
                    q = [row_a[j], row_b[j], row_b[j + 1], row_a[j + 1]]
                else:
                    q = [row_a[j], row_a[j + 1], row_b[j + 1], row_b[j]]
                q = list(dict.fromkeys(int(x) for x in q))
                counts.append(len(q))
                indices.extend(q)

    # eyelids: skin wraps each eyeball; inside the almond opening it tucks behind it
    eyes = params["eyes"]
    eye_open = np.zeros((len(pts), 2))
    lid_offsets = np.zeros((len(pts), 2, 3))
    for e, (_side, c) in enumerate(sorted(eyes["centres"].items())):
        pts, eye_open[:, e], closed = _eyelid(
            pts, np.asarray(c, float), eyes, np.sign(c[0]), centre
        )
        lid_offsets[:, e] = closed - pts

    # UVs: grid index space, so texels follow the grid density; inner strips sit in a band
    st = np.zeros((len(pts), 2))
    jj, ii = np.meshgrid(np.arange(nc), np.arange(nr))
    st[: nr * nc, 0] = (jj / (nc - 1)).reshape(-1)
    st[: nr * nc, 1] = (0.02 + 0.93 * ii / (nr - 1)).reshape(-1)
    st[lower_copy] = st[gid[row_m, slit_cols]]
    for k in range(1, k_rows + 1):
        st[strips["upper"][k], 0] = st[strips["upper"][0], 0]
        st[strips["lower"][k], 0] = st[strips["lower"][0], 0]
        st[strips["upper"][k], 1] = 0.975
        st[strips["lower"][k], 1] = 0.965
    st[pole] = (0.5, 0.95)
    col = np.concatenate(
        [np.tile(np.arange(nc), nr), slit_cols, np.tile(slit_cols, 2 * k_rows), [-1]]
    )
    tags = {
        "side": side,
        "s": s_all,
        "h": h_all,
        "depth": depth,
        "col": col,
        "blinkLeft": lid_offsets[:, 0],
        "blinkRight": lid_offsets[:, 1],
        "eyeOpenLeft": eye_open[:, 0],
        "eyeOpenRight": eye_open[:, 1],
    }
    mesh = MeshData("Face", pts, np.array(counts), np.array(indices, dtype=np.int64), st, tags)
    mesh.tags["landmark:upperLipCenter"] = np.array([gid[row_m, mid]])
    mesh.tags["landmark:lowerLipCenter"] = np.array([lower_copy[mid - jl - 1]])
    mesh.tags["landmark:mouthCornerLeft"] = np.array([gid[row_m, jr]])
    mesh.tags["landmark:mouthCornerRight"] = np.array([gid[row_m, jl]])
    chin_row = int(np.argmin(np.abs(rows - np.arctan2(10.6 - centre[1], 9.0 - centre[2]))))
    nose_row = int(np.argmax(np.where(np.abs(rows) < 0.5, dist.reshape(nr, nc)[:, mid], 0)))
    mesh.tags["landmark:chin"] = np.array([gid[chin_row, mid]])
    mesh.tags["landmark:noseTip"] = np.array([gid[nose_row, mid]])
    mesh.tags["seam"] = np.stack([gid[:, 0], gid[:, nc - 1]], 1)
    mesh.tags["frame"] = fr
    mesh.tags["strips"] = strips
    mesh.tags["lower_copy"] = lower_copy
    mesh.tags["slit_upper"] = gid[row_m, slit_cols]
    return mesh


def _eyelid(pts: np.ndarray, c: np.ndarray, eyes: dict, side_sign: float, origin: np.ndarray):
    """Wrap skin over one eyeball and open the almond; returns points and the opening mask.

    Each point slides along its own ray from the grid's centre, so the lids stay a
    height field over the grid and cannot fold.
    """
    radius, gap = eyes["radius"], eyes["lid_gap"]
    ray = pts - origin
    t = np.linalg.norm(ray, axis=1)
    dirs = ray / np.maximum(t, 1e-9)[:, None]
    oc = origin - c
    b = dirs @ oc
    cc = oc @ oc

    def exit_t(r: float) -> np.ndarray:
        disc = b * b - (cc - r * r)
        return np.where(disc > 0, -b + np.sqrt(np.maximum(disc, 0.0)), np.nan)

    lid_t = exit_t(radius + gap)
    k = 0.3
    hgt = np.clip(0.5 + 0.5 * np.nan_to_num(t - lid_t, nan=1e9) / k, 0.0, 1.0)
    wrapped = np.where(
        np.isfinite(lid_t), np.nan_to_num(lid_t + (t - lid_t) * hgt + k * hgt * (1 - hgt)), t
    )
    q = pts - c
    alpha = np.degrees(np.arctan2(q[:, 0] * side_sign, q[:, 2]))
    beta = np.degrees(np.arctan2(q[:, 1], np.hypot(q[:, 0], q[:, 2])))
    od = eyes["opening_deg"]
    span = np.where(alpha >= 0, od["lateral"], od["medial"])
    x = np.clip(alpha / span, -1.5, 1.5)
    centre_b = 2.0 + 0.05 * alpha
    upper = od["upper"] * np.clip(1.0 - x**2, 0.0, 1.0) ** 0.75
    lower = od["lower"] * np.clip(1.0 - x**2, 0.0, 1.0) ** 0.9
    rel = beta - centre_b
    edge = np.where(rel >= 0, rel / np.maximum(upper, 1e-3), -rel / np.maximum(lower, 1e-3))
    inner_t = exit_t(radius - 0.3)
    ok = np.isfinite(inner_t) & (q[:, 2] > 0) & (np.abs(x) < 1.0)
    opening = np.where(ok, np.clip((1.05 - edge) / 0.25, 0.0, 1.0), 0.0)
    target = np.where(ok, wrapped + (np.nan_to_num(inner_t) - wrapped) * opening, wrapped)
    return origin + dirs * target[:, None], opening, origin + dirs * wrapped[:, None]
