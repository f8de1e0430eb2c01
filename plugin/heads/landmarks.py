"""Finding a head's landmarks from its geometry and shapes, written as a layer over the asset.

The lips are found where the mesh parts when the mouth opens: pairs of points that lie
together at rest and far apart with the jaw open (au09_jawOpenWide, through the head's
mapping) are the lip seam, its upper and lower halves told apart by how far each point
drops. Nothing asks for a gap at rest, so sealed, overlapping and open lips are found
alike: the upper lip centre is the lowest point of the seam's upper half on the midline
(the edge of the upper lip's inner contour; of equal heights the most forward), the lower
lip centre the point of the lower half on the midline nearest to it at rest. The corners
are the seam's ends across the face, the chin the most forward-down midline point
that follows the jaw, the nose tip the most forward midline point above the mouth, and
upperIncisorEdge the lowest point behind the lips on the midline that stays put when the
jaw opens. tongueTip is the point inside the mouth that travels furthest forward under the
tongue AU (au04_tongueBetweenTeeth); when no shape carries the tongue forward, the front-most
point of a mesh named like a tongue that follows the jaw, lies inside the lower teeth and
away from them (not the gums). Everything is posed through UsdSkel (diviseme.heads.calibrate).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import StageError
from ..usd.schema import INCISOR_EDGE, MOUTH_PART_LANDMARKS, REQUIRED_LANDMARKS, TONGUE_TIP
from .calibrate import pose_points

OPEN_AU = "au09_jawOpenWide"
#: Points at most this far apart at rest (mm) may be the two lips of a closed mouth.
SEAM_REST_MM = 4.0
#: A seam pair separates by at least this share of the widest separation when the jaw opens.
SEAM_SHARE = 0.2
#: The corners end the part of the seam whose lips lie this close at rest (mm), or within
#: this factor of the lip centres' rest gap when the mouth rests open.
CORNER_GAP_MM = 1.5
CORNER_GAP_FACTOR = 1.5
#: The midline band (mm either side) where the lip centres, chin and nose tip are looked for.
MIDLINE_MM = 1.5
#: Upper-lip points this close in height (mm) to the lowest are as low: the most forward wins.
LOWEST_TIE_MM = 0.05
#: A second lower-lip point this close (mm) in distance to the upper lip centre as the one
#: taken makes the pick unsure; so do mouth corners this far (mm) from mirroring each other.
UNSURE_LIP_MM = 0.1
UNSURE_CORNER_MM = 2.0
#: A point that moves less than this (mm) with the jaw open stays put (the upper teeth).
STILL_MM = 0.5
#: The AU that shows the tongue tip between the teeth (the dental fricatives).
TONGUE_AU = "au04_tongueBetweenTeeth"
#: A point the tongue AU carries at least this far forward (mm) shows the tongue: the tip.
TONGUE_FORWARD_MM = 1.0
#: Where a tongue tip may lie at rest, from the upper lip centre (mm): behind it, across
#: the midline either side, and below (negative) or above it.
TONGUE_BEHIND_MM = (1.0, 40.0)
TONGUE_ACROSS_MM = 4.0
TONGUE_HEIGHT_MM = (-25.0, 10.0)
#: Points of a tongue-named mesh this close to the teeth (mm) are gums, not tongue (as the
#: sample head's mouth texture tells them apart: data/ict_head.json gums_near_teeth_cm).
GUMS_MM = 3.0
#: A teeth point within this height (mm) of a tongue point, further forward, puts it
#: inside the dental arch (the labial gums lie in front of the teeth).
ARCH_HEIGHT_MM = 3.0
#: The most points of a mesh the search takes: the pairs within SEAM_REST_MM grow with the
#: square of the density (225,000 points: 1.0 GB and 10 s of CPU, benchmarks/
#: bench_large_head.py); a denser head is refused before anything is posed.
MAX_POINTS = 250_000
#: Candidate points labelled with their index in the picture, per unsure landmark.
CANDIDATE_LABELS = 12
#: Pairs of points measured at a time in the seam search.
_BLOCK = 1 << 20

__all__ = ["MAX_POINTS", "refuse_dense", "FoundLandmarks", "find_landmarks", "landmark_layer", "plot_landmarks"]


@dataclass
class FoundLandmarks:
    """Landmark -> (mesh path, point index), with the world positions and the frame used."""

    marks: dict[str, tuple[str, int]]
    positions: dict[str, np.ndarray]
    up: np.ndarray
    left: np.ndarray
    forward: np.ndarray
    face_points: np.ndarray
    to_mm: float
    how: dict[str, str] | None = None  # landmark -> how it was found, where it is not obvious
    unsure: dict[str, str] = field(default_factory=dict)  # landmark -> why the pick is unsure
    candidates: dict[str, list[int]] = field(default_factory=dict)  # face points considered

    def override(self, name: str, index: int, points: np.ndarray, mesh: str) -> None:
        """Put landmark ``name`` on point ``index`` of ``mesh`` (whose rest points are
        ``points``), as a person picked it; it is then no longer unsure."""
        self.marks[name] = (mesh, int(index))
        self.positions[name] = points[int(index)]
        self.unsure.pop(name, None)
        if self.how is not None:
            self.how[name] = "set by hand (--set)"


def _opening(binding, shape_map, mesh, au: str = OPEN_AU) -> dict[str, float]:
    """Token -> weight of ``mesh`` with ``au`` (the widest opening) at 1."""
    if mesh is None or au not in shape_map.au_names:
        return {}
    row = shape_map.gains[shape_map.au_names.index(au)]
    weights = {t: float(min(1.0, g)) for t, g in zip(shape_map.shape_names, row) if g > 0}
    return {t: w for t, w in weights.items() if t in mesh.tokens}


def find_landmarks(stage, binding, shape_map) -> FoundLandmarks:
    """The six face landmarks (and upperIncisorEdge when teeth are found) of a bound head."""
    from pxr import UsdGeom

    face = binding.face_mesh
    prim = stage.GetPrimAtPath(face.mesh)
    where = str(face.mesh)
    if OPEN_AU not in shape_map.au_names:
        raise StageError(f"finding the lips needs {OPEN_AU}, which this head does not bind", where)
    if face.points > MAX_POINTS:
        raise _too_dense(face.points, where)
    to_mm = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
    rest, opened = pose_points(stage, prim, [{}, _opening(binding, shape_map, face)])
    moved = np.linalg.norm(opened - rest, axis=1) * to_mm
    if moved.max() < 2.0:
        raise StageError(f"{OPEN_AU} moves the face mesh {moved.max():.2f} mm at most: its "
                         "shapes move nothing, so the lips cannot be found from them", where)
    skin = _largest_component(prim, len(rest))
    seam = _seam(rest, opened, skin, to_mm)
    if seam is None:
        raise StageError("no points lie within 4 mm of each other: the mesh is too coarse "
                         "to find the lips on", where)
    up = np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == "Z" else np.array(
        [0.0, 1.0, 0.0])
    drop = (opened - rest) @ up
    lower_first = drop[seam[:, 0]] < drop[seam[:, 1]]
    lower = np.unique(np.where(lower_first, seam[:, 0], seam[:, 1]))
    upper = np.unique(np.where(lower_first, seam[:, 1], seam[:, 0]))
    centre = rest[np.union1d(lower, upper)].mean(axis=0)
    ahead = centre - rest.mean(axis=0)
    ahead -= up * (ahead @ up)
    forward = ahead / np.linalg.norm(ahead)
    left = np.cross(up, forward)  # the subject's left: +X for a face looking +Z with Y up

    def on_midline(ids, origin, band=MIDLINE_MM):
        ids = np.asarray(ids)
        return ids[np.abs((rest[ids] - origin) @ left) * to_mm <= band]

    def most(ids, direction, what):
        if not len(ids):
            raise StageError(f"found no point for {what} on the face's midline", where)
        return int(ids[np.argmax(rest[ids] @ direction)])

    # the lip centres: the upper lip's lowest midline point of the seam and the lower lip's
    # midline point nearest to it (a gap, a seal and an overlap read alike)
    ups = np.where(lower_first, seam[:, 1], seam[:, 0])
    lows = np.where(lower_first, seam[:, 0], seam[:, 1])
    mid_up = np.intersect1d(on_midline(upper, centre), ups)
    mid_low = np.intersect1d(on_midline(lower, centre), lows)
    if not len(mid_up) or not len(mid_low):
        raise StageError("the lips part nowhere on the face's midline", where)
    height = rest[mid_up] @ up
    lowest = mid_up[height <= height.min() + LOWEST_TIE_MM / to_mm]
    upper_lip = int(lowest[np.argmax(rest[lowest] @ forward)])
    reach = np.linalg.norm(rest[mid_low] - rest[upper_lip], axis=1) * to_mm
    ranked = np.argsort(reach, kind="stable")
    lower_lip = int(mid_low[ranked[0]])
    unsure = {}
    if len(ranked) > 1 and reach[ranked[1]] - reach[ranked[0]] <= UNSURE_LIP_MM:
        unsure["lowerLipCenter"] = (
            f"points {lower_lip} and {int(mid_low[ranked[1]])} of the lower lip lie "
            f"{reach[ranked[0]]:.2f} and {reach[ranked[1]]:.2f} mm from the upper lip centre")
    pair = np.linalg.norm(rest[ups] - rest[lows], axis=1) * to_mm
    closest = float(np.linalg.norm(rest[upper_lip] - rest[lower_lip]) * to_mm)
    # the corners: the ends of the seam where the lips lie as close as at their centres
    near = seam[pair <= max(CORNER_GAP_MM, CORNER_GAP_FACTOR * closest)]
    ends = np.unique(near) if len(near) else np.union1d(lower, upper)
    lateral = (rest[ends] - centre) @ left
    corner_l, corner_r = ends[np.argmax(lateral)], ends[np.argmin(lateral)]
    mirror = rest[corner_r] - left * (2.0 * ((rest[corner_r] - centre) @ left))
    skew = float(np.linalg.norm(rest[corner_l] - mirror)) * to_mm
    mid = 0.5 * (rest[corner_l] + rest[corner_r])
    if skew > UNSURE_CORNER_MM:
        unsure["mouthCornerLeft"] = (f"the corners are {skew:.1f} mm from mirroring each other "
                                     "across the face's midline")
    marks = {
        "upperLipCenter": upper_lip,
        "lowerLipCenter": lower_lip,
        "mouthCornerLeft": int(corner_l),
        "mouthCornerRight": int(corner_r),
    }
    candidates = {"upperLipCenter": [int(i) for i in mid_up],
                  "lowerLipCenter": [int(i) for i in mid_low],
                  "mouthCornerLeft": [int(i) for i in ends[lateral > 0]],
                  "mouthCornerRight": [int(i) for i in ends[lateral < 0]]}
    everything = skin
    height = (rest[skin] - mid) @ up
    lip_drop = moved[marks["lowerLipCenter"]]
    jaw = everything[(height < 0) & (moved[skin] > 0.5 * lip_drop)]
    marks["chin"] = most(on_midline(jaw, mid), (forward - up) / np.sqrt(2.0), "the chin")
    marks["noseTip"] = most(on_midline(everything[height > 0], mid), forward, "the nose tip")
    found = {n: (where, i) for n, i in marks.items()}
    edge = _incisor_edge(stage, binding, shape_map, rest[marks["upperLipCenter"]], up, left,
                         forward, to_mm)
    if edge is not None:
        found[INCISOR_EDGE] = edge[:2]
    positions = {n: rest[i] for n, i in marks.items()}
    if edge is not None:
        positions[INCISOR_EDGE] = edge[2]
    how = {}
    tip = _tongue_tip(stage, binding, shape_map, rest[marks["upperLipCenter"]], up, left, forward,
                      to_mm, skin, edge[0] if edge is not None else None)
    if tip is not None:
        found[TONGUE_TIP] = tip[:2]
        positions[TONGUE_TIP] = tip[2]
        how[TONGUE_TIP] = tip[3]
    return FoundLandmarks(found, positions, up, left, forward, rest, to_mm, how, unsure,
                          candidates)


def _too_dense(count: int, where: str, tool: str = "head landmarks") -> StageError:
    if tool == "head landmarks":
        return StageError(f"the mesh has {count:,} points; head landmarks takes meshes of at "
                          f"most {MAX_POINTS:,} (its search grows with the square of the "
                          "density): decimate it, or pick the landmarks by hand with "
                          "DivisemeFaceLandmarksAPI", where)
    return StageError(f"the mesh has {count:,} points; {tool} takes meshes of at most "
                      f"{MAX_POINTS:,} (it poses every point for every shape): decimate it",
                      where)


def refuse_dense(stage, tool: str = "head landmarks") -> None:
    """StageError before anything is read but the point counts, when a mesh of ``stage``
    has more points than ``tool`` takes (every mesh of a head is posed by it)."""
    from pxr import UsdGeom

    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.PointBased):
            points = UsdGeom.PointBased(prim).GetPointsAttr().Get()
            if points is not None and len(points) > MAX_POINTS:
                raise _too_dense(len(points), str(prim.GetPath()), tool)


def _seam(rest: np.ndarray, opened: np.ndarray, skin: np.ndarray, to_mm: float):
    """The pairs of skin points close at rest that part as the jaw opens, in (i, j) order.

    The separation of every pair within SEAM_REST_MM is computed a block at a time, so
    the memory beyond the pairs themselves stays bounded on a dense mesh.
    """
    from scipy.spatial import cKDTree

    pairs = cKDTree(rest[skin]).query_pairs(SEAM_REST_MM / to_mm, output_type="ndarray")
    if not len(pairs):
        return None
    sep = np.empty(len(pairs))
    for start in range(0, len(pairs), _BLOCK):
        a, b = skin[pairs[start:start + _BLOCK, 0]], skin[pairs[start:start + _BLOCK, 1]]
        gap = np.linalg.norm(rest[a] - rest[b], axis=1) * to_mm
        sep[start:start + _BLOCK] = np.linalg.norm(opened[a] - opened[b], axis=1) * to_mm - gap
    seam = skin[pairs[sep > SEAM_SHARE * sep.max()]]
    return seam[np.lexsort((seam[:, 1], seam[:, 0]))]  # ties below resolve the same every run


def _largest_component(prim, count: int) -> np.ndarray:
    """Point indices of the mesh's largest connected piece (the skin, not teeth or eyes)."""
    from pxr import UsdGeom
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    if not len(counts):
        return np.arange(count)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    nxt = np.arange(len(indices)) + 1
    nxt[np.cumsum(counts) - 1] = np.cumsum(counts) - counts  # each face closes on itself
    graph = coo_matrix((np.ones(len(indices)), (indices, indices[nxt])), shape=(count, count))
    del starts
    _, labels = connected_components(graph, directed=False)
    return np.flatnonzero(labels == np.bincount(labels).argmax())


def _incisor_edge(stage, binding, shape_map, lip, up, left, forward, to_mm):
    """(mesh, index, position) of the upper incisors' edge, or None when no teeth are found."""
    from pxr import Usd, UsdGeom

    best = None
    shaped = {m.mesh: m for m in binding.mesh_shapes}
    for prim in Usd.PrimRange(stage.GetPrimAtPath(binding.skel_root)):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = shaped.get(prim.GetPath())
        try:
            rest, opened = pose_points(stage, prim, [{}, _opening(binding, shape_map, mesh)
                                                     if mesh else {}])
        except StageError:  # not bound to the skeleton: not part of the head
            continue
        offset = rest - lip
        behind = -(offset @ forward) * to_mm
        ok = ((np.abs(offset @ left) * to_mm <= 4.0) & (behind >= 1.0) & (behind <= 15.0)
              & ((offset @ up) * to_mm >= -8.0) & ((offset @ up) * to_mm <= 5.0)
              & (np.linalg.norm(opened - rest, axis=1) * to_mm < STILL_MM))
        ids = np.flatnonzero(ok)
        if not len(ids):
            continue
        low = (rest[ids] @ up)
        lowest = ids[low <= low.min() + 0.5 / to_mm]
        lateral = np.round(offset[lowest] @ left * to_mm, 2)
        pick = int(lowest[np.lexsort((-lateral, np.abs(lateral)))[0]])  # midmost; ties: left
        if best is None or rest[pick] @ up < best[2] @ up:
            best = (str(prim.GetPath()), pick, rest[pick])
    return best


def _tongue_tip(stage, binding, shape_map, lip, up, left, forward, to_mm, skin, teeth_mesh):
    """(mesh, index, position, how) of the tongue's tip, or None when no tongue is found.

    The point inside the mouth that the tongue AU carries furthest forward, when one travels
    TONGUE_FORWARD_MM or more; else the front-most tongue point of a mesh named like a
    tongue (``_resting_tip``). ``skin``: the face mesh's skin points, never the tongue."""
    from pxr import Usd, UsdGeom

    shaped = {m.mesh: m for m in binding.mesh_shapes}
    face = binding.face_mesh.mesh
    best, named, teeth = None, [], []
    for prim in Usd.PrimRange(stage.GetPrimAtPath(binding.skel_root)):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        mesh = shaped.get(prim.GetPath())
        try:
            rest, shown, opened = pose_points(stage, prim, [
                {}, _opening(binding, shape_map, mesh, TONGUE_AU),
                _opening(binding, shape_map, mesh)])
        except StageError:  # not bound to the skeleton: not part of the head
            continue
        name = prim.GetName().lower()
        if "teeth" in name or "tooth" in name or str(prim.GetPath()) == teeth_mesh:
            teeth.append(rest)
        offset = rest - lip
        behind = -(offset @ forward) * to_mm
        height = (offset @ up) * to_mm
        inside = ((behind >= TONGUE_BEHIND_MM[0]) & (behind <= TONGUE_BEHIND_MM[1])
                  & (np.abs(offset @ left) * to_mm <= TONGUE_ACROSS_MM)
                  & (height >= TONGUE_HEIGHT_MM[0]) & (height <= TONGUE_HEIGHT_MM[1]))
        if prim.GetPath() == face:
            inside[skin] = False  # the lips and the skin are no tongue
        ids = np.flatnonzero(inside)
        if not len(ids):
            continue
        ahead = ((shown - rest) @ forward) * to_mm
        pick = int(ids[np.argmax(ahead[ids])])
        if ahead[pick] >= TONGUE_FORWARD_MM and (best is None or ahead[pick] > best[3]):
            best = (str(prim.GetPath()), pick, rest[pick], float(ahead[pick]))
        if "tongue" in name:
            moved = np.linalg.norm(opened - rest, axis=1) * to_mm
            named.append((str(prim.GetPath()), rest, ids, moved))
    if best is not None:
        return (*best[:3], f"travels furthest forward under {TONGUE_AU} ({best[3]:.1f} mm)")
    for path, rest, ids, moved in named:
        pick = _resting_tip(rest, ids, moved, teeth, lip, up, left, forward, to_mm)
        if pick is not None:
            return (path, pick, rest[pick], f"no shape carries the tongue forward: the front-most "
                    "point of the tongue (following the jaw, inside the lower teeth, "
                    f"{GUMS_MM:g} mm or more from them)")
    return None


def _resting_tip(rest, ids, moved, teeth, lip, up, left, forward, to_mm) -> int | None:
    """The front-most tongue point among ``ids`` of a tongue-named mesh: it follows the jaw
    (the palate's gums stay), and it lies inside the dental arch and away from the teeth
    (the gums hug them). Ties within 0.1 mm of the front: the midmost."""
    from scipy.spatial import cKDTree

    if moved.max() > STILL_MM:
        ids = ids[moved[ids] > 0.5 * moved.max()]
    if teeth and len(ids):
        teeth_points = np.concatenate(teeth)
        ids = ids[cKDTree(teeth_points).query(rest[ids])[0] * to_mm >= GUMS_MM]
        mid = teeth_points[np.abs((teeth_points - lip) @ left) * to_mm <= TONGUE_ACROSS_MM]
        ids = np.array([i for i in ids if np.any(
            (np.abs((mid - rest[i]) @ up) * to_mm <= ARCH_HEIGHT_MM)
            & ((mid - rest[i]) @ forward > 0))], dtype=np.int64)
    if not len(ids):
        return None
    front = rest[ids] @ forward
    lead = ids[front >= front.max() - 0.1 / to_mm]
    return int(lead[np.argmin(np.abs((rest[lead] - lip) @ left))])


def landmark_layer(head: Path, found: FoundLandmarks):
    """An anonymous layer over ``head`` with the landmarks (anchor it before saving)."""
    from pxr import Usd

    from ..usd.overlay import overlay_layer
    from ..usd.schema import apply_landmarks

    layer = overlay_layer(head, "landmarks.usda")
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(layer)
    by_mesh: dict[str, dict[str, int]] = {}
    for name, (mesh, index) in found.marks.items():
        by_mesh.setdefault(mesh, {})[name] = index
    for mesh, marks in by_mesh.items():
        names = [n for n in (*REQUIRED_LANDMARKS, *MOUTH_PART_LANDMARKS) if n in marks]
        apply_landmarks(stage.GetPrimAtPath(mesh), names, [marks[n] for n in names])
    return layer


def plot_landmarks(found: FoundLandmarks, target: Path, title: str) -> None:
    """A front and a side view of the face's points with the found landmarks, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..atomic import atomic_path

    mid = 0.5 * (found.positions["mouthCornerLeft"] + found.positions["mouthCornerRight"])
    pts = (found.face_points - mid) * found.to_mm
    keep = (pts @ found.forward > -40) & (np.abs(pts @ found.up) < 110)
    pts = pts[keep]
    fig, axes = plt.subplots(1, 3, figsize=(15, 6), dpi=100,
                             gridspec_kw={"width_ratios": [1.2, 1, 1.2]})
    views = (("front", found.left, found.up, None),
             ("side (facing right)", found.forward, found.up, None),
             ("the mouth, front", found.left, found.up, (35.0, 14.0)))
    for ax, (name, h_axis, v_axis, box) in zip(axes, views):
        ax.scatter(pts @ h_axis, pts @ v_axis, s=0.3 if box is None else 2.0, c="0.7",
                   linewidths=0)
        if box is not None:
            ax.set_xlim(-box[0], box[0])
            ax.set_ylim(-box[1], box[1])
        if box is not None:  # the candidates: the seam's midline points and its ends
            for mark, ids in found.candidates.items():
                q = (found.face_points[ids] - mid) * found.to_mm
                ax.scatter(q @ h_axis, q @ v_axis, s=9, c="C0", linewidths=0)
                if mark in found.unsure:  # the points a person may pick with --set
                    for i, c in zip(ids[:CANDIDATE_LABELS], q[:CANDIDATE_LABELS]):
                        ax.annotate(str(i), (c @ h_axis, c @ v_axis), xytext=(2, -8),
                                    fontsize=5, textcoords="offset points", color="C0")
        for label, p in found.positions.items():
            q = (p - mid) * found.to_mm
            colour = "C1" if label in found.unsure else "C3"
            ax.plot(q @ h_axis, q @ v_axis, "o", ms=5, mfc="none", mec=colour, mew=1.4)
            ax.annotate(label + (" (unsure)" if label in found.unsure else ""),
                        (q @ h_axis, q @ v_axis), xytext=(6, 4), fontsize=7,
                        textcoords="offset points", color=colour)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("mm")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
