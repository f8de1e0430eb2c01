"""A shot stage as one Mitsuba scene, built once; each frame only re-poses the meshes."""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from diviseme.errors import RenderError, StageError
from diviseme.heads.cavity import cavity_parameters, read_cavity
from diviseme.measure.skinning import SkelPoser, smooth_normals
from diviseme.usd.open_stage import open_stage as open_usd
from diviseme.usd.schema import stage_frame_rate

from .camera import View, find_camera, framing_view, sensor_dict, usd_view
from .geometry import RenderMesh, read_mesh_cached, renderable_meshes
from .lights import rig_emitters, usd_emitters
from .materials import CAVITY_ATTRIBUTE, MaterialLibrary, with_cavity

#: the aov integrator's channels, in this order (the beauty's R, G, B, A come apart)
AOVS = "depth:depth,normal:sh_normal,albedo:albedo"


def open_stage(path: str | os.PathLike) -> Usd.Stage:
    """The shot stage at ``path`` with every sublayer present, or a StageError saying why not."""
    stage = open_usd(path)
    _refuse_unresolved_heads(stage, path)
    root = stage.GetRootLayer()
    for sub in root.subLayerPaths:
        if Sdf.Layer.FindOrOpenRelativeToLayer(root, sub) is None:
            raise StageError(f"cannot load its sublayer {sub}; the shot is incomplete without it",
                             str(path))
    from diviseme.usd.validate.gate import refuse_unusable

    refuse_unusable(stage, str(path))  # a reference missing, a head that cannot be posed
    return stage


def _refuse_unresolved_heads(stage: Usd.Stage, path) -> None:
    """A character's head reference that did not resolve fails here, not as an empty frame."""
    for error in stage.GetCompositionErrors():
        if "for reference" in str(error).lower():
            raise StageError(f"a character's head does not compose: {str(error).strip()[:300]} "
                             "(a moved head, or the bundled head without 'eval \"$(diviseme "
                             "env)\"' in another USD host)", str(path))


def shot_name(path: str | os.PathLike) -> str:
    """The name frames are called by: the stage's stem, or its folder's for a plain shot.usda."""
    path = Path(path)
    stem = path.name.split(".")[0]
    if stem.lower() in ("shot", "stage", "scene") and path.resolve().parent.name:
        return path.resolve().parent.name
    return stem


def render_space(stage: Usd.Stage) -> np.ndarray:
    """Row-vector matrix from stage space to metres with Y up (Mitsuba's convention here)."""
    scale = float(UsdGeom.GetStageMetersPerUnit(stage) or 0.01)
    matrix = np.eye(4) * scale
    matrix[3, 3] = 1.0
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        # Z up -> Y up: (x, y, z) -> (x, z, -y)
        matrix[:3, :3] = scale * np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)
    return matrix


def mitsuba_mesh(key: str, mesh: RenderMesh, points: np.ndarray, normals: np.ndarray, bsdf,
                 cavity_shade: np.ndarray | None = None, triangles: np.ndarray | None = None):
    """A Mitsuba mesh of ``mesh``'s triangles (or the subset ``triangles``, one material's)
    at ``points`` (per render vertex), with its BSDF and the mouth's cavity term as a vertex
    attribute when it has one."""
    import mitsuba as mi

    props = mi.Properties()
    props["bsdf"] = bsdf
    triangles = mesh.triangles if triangles is None else triangles
    m = mi.Mesh(key, len(mesh.corner_point), len(triangles), props=props,
                has_vertex_normals=True, has_vertex_texcoords=mesh.uvs is not None)
    p = mi.traverse(m)
    p["faces"] = type(p["faces"])(triangles.ravel())
    p["vertex_positions"] = type(p["vertex_positions"])(points.ravel())
    p["vertex_normals"] = type(p["vertex_normals"])(normals.ravel())
    if mesh.uvs is not None:
        p["vertex_texcoords"] = type(p["vertex_texcoords"])(mesh.uvs.ravel())
    if cavity_shade is not None:
        m.add_attribute(CAVITY_ATTRIBUTE, 1, cavity_shade.tolist())
    p.update()
    return m


@dataclass
class _Item:
    key: str
    mesh: RenderMesh
    animated: bool
    parts: tuple[str, ...] = ()  # the Mitsuba meshes it is drawn as, one a material


def _material_parts(prim: Usd.Prim, mesh: RenderMesh, materials: MaterialLibrary):
    """(triangle mask or None for all, BSDF) per material: each GeomSubset of the
    materialBind family with a material of its own, then the rest with the mesh's."""
    from pxr import UsdShade

    subsets = UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets()
    if not subsets or mesh.triangle_face is None:
        return [(None, materials.bsdf_for(prim))]
    left = np.ones(len(mesh.triangles), dtype=bool)
    parts = []
    for subset in subsets:
        bound, _ = UsdShade.MaterialBindingAPI(subset.GetPrim()).ComputeBoundMaterial()
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        chosen = np.isin(mesh.triangle_face, faces) & left
        if bound and chosen.any():
            parts.append((chosen, materials.bsdf_for(subset.GetPrim())))
            left &= ~chosen
    if left.any() or not parts:
        parts.append((left if parts else None, materials.bsdf_for(prim)))
    return parts


class ShotScene:
    """Reads the stage, builds the Mitsuba scene once, and poses it per time code."""

    def __init__(self, stage_path: str | os.PathLike, width: int, height: int, spp: int,
                 camera: str | None = None, warn: Callable[[str], None] | None = None,
                 stage: Usd.Stage | None = None, conform: str = "expandAperture"):
        import mitsuba as mi

        self.warn = warn or (lambda msg: warnings.warn(msg, stacklevel=2))
        self.path = Path(stage_path).resolve()
        self.stage = stage if stage is not None else open_stage(self.path)
        stage = self.stage
        self.fps = stage_frame_rate(stage)  # exact, from the speech data: no text round trip
        self.tcps = Fraction(stage.GetTimeCodesPerSecond() or 24).limit_denominator(1001)
        self.start, self.end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
        t0 = Usd.TimeCode(self.start) if stage.HasAuthoredTimeCodeRange() else Usd.TimeCode(0)
        self.to_render = render_space(stage)
        self.poser = SkelPoser(stage)
        self.items: list[_Item] = []
        for n, prim in enumerate(renderable_meshes(stage, t0)):
            mesh = read_mesh_cached(prim, t0)
            if mesh is None:
                continue
            d = self.poser.deformers[mesh.path]
            animated = bool(d.skel_query and d.skel_query.GetAnimQuery()) or \
                prim.GetPointsAttr().GetNumTimeSamples() > 1
            key = f"m{n}_" + re.sub(r"\W", "_", prim.GetPrim().GetName())
            self.items.append(_Item(key, mesh, animated))
        if not self.items:
            raise StageError("no renderable mesh: nothing visible with faces and points; the "
                             "stage needs a UsdGeom.Mesh of default or render purpose",
                             str(self.path))
        materials = MaterialLibrary(t0, self.warn)
        masked = False
        # the path tracer shadows the lights itself: only part of the term is left to apply
        cavity_exponent = float(cavity_parameters()["render_exponents"]["mitsuba"])
        # The beauty's integrator alone; the AOVs are a second, cheaper render of the same
        # scene (aov_integrator): Mitsuba's aov integrator wrapped around the path tracer
        # launches two full-size kernels that together cost 1.6x the two renders apart.
        scene: dict = {"type": "scene", "integrator": {
            "type": "path", "max_depth": 6, "hide_emitters": True}}
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        self._mi_meshes = {}
        self._last: dict[str, np.ndarray] = {}  # points last sent to Mitsuba, by mesh key
        self.cavity_meshes: list[str] = []  # meshes whose colour the mouth's cavity darkens
        self.bsdfs: dict[str, dict] = {}  # by mesh key: the BSDF dict each mesh was made with
        self.cavity_shades: dict[str, np.ndarray] = {}  # by mesh key, per render vertex
        self.part_triangles: dict[str, np.ndarray] = {}  # by mesh key: its material's triangles
        for item in self.items:
            pts, normals = self._posed(item, t0)
            self._last[item.key] = pts
            lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
            prim = stage.GetPrimAtPath(item.mesh.path)
            cavity = read_cavity(prim, item.mesh.n_points)
            keys = []
            shade = (cavity[item.mesh.corner_point] ** cavity_exponent
                     if cavity is not None else None)
            for n_part, (mask, bsdf) in enumerate(_material_parts(prim, item.mesh, materials)):
                masked = masked or bsdf.get("type") == "mask"
                key = item.key if n_part == 0 else f"{item.key}_p{n_part}"
                triangles = item.mesh.triangles if mask is None else item.mesh.triangles[mask]
                self.bsdfs[key] = with_cavity(bsdf) if cavity is not None else bsdf
                self.part_triangles[key] = triangles
                if shade is not None:
                    self.cavity_shades[key] = shade
                m = mitsuba_mesh(key, item.mesh, pts, normals, mi.load_dict(self.bsdfs[key]),
                                 shade, triangles)
                scene[key] = m
                self._mi_meshes[key] = m
                keys.append(key)
            item.parts = tuple(keys)
            if cavity is not None:
                self.cavity_meshes.append(item.mesh.path)
        if masked:
            # the path tracer's shadow rays stop at any surface; volpath's pass through the
            # null part of a mask, so a clear cornea or a cut-out card casts no shadow
            scene["integrator"]["type"] = "volpath"
        cam = find_camera(stage, camera)
        if cam is None:
            lo, hi = self._subject_bounds(t0, lo, hi)
        self.view: View = (usd_view(cam, t0, self.to_render, width / height, conform)
                           if cam is not None
                           else framing_view(lo, hi, width / height))
        scene["sensor"] = sensor_dict(self.view, width, height, spp)
        lights = usd_emitters(stage, t0, self.to_render, self.warn)
        self.light_source = "stage" if lights else "default three-point rig"
        if not lights:
            radius = 0.5 * float(np.linalg.norm(hi - lo))
            lights = rig_emitters(0.5 * (lo + hi), radius, self.view.origin, self.view.up)
        scene.update(lights)
        self.scene_dict = scene  # what mi.load_dict was given (benchmarks rebuild from it)
        try:
            self.scene = mi.load_dict(scene)
        except RuntimeError as exc:
            raise RenderError(f"Mitsuba could not build the scene: {exc}", str(self.path)) from None
        self.aov_dict = {"type": "aov", "aovs": AOVS}
        self.aov_integrator = mi.load_dict(self.aov_dict)
        self.params = mi.traverse(self.scene)
        self._float = type(self.params[f"{self.items[0].key}.vertex_positions"])

    def _subject_bounds(self, time: Usd.TimeCode, lo: np.ndarray, hi: np.ndarray):
        """What the framing camera fits: a body's head and shoulders (from the face's posed
        landmarks, diviseme.usd.framing), else every mesh (``lo``, ``hi``)."""
        from diviseme.usd.framing import face_marks, head_region

        posed = {item.mesh.path: self.poser.world_points(item.mesh.path, time)
                 for item in self.items}
        marks, _ = face_marks(self.stage, self.stage.GetPseudoRoot(), posed)
        if not marks:
            return lo, hi
        m = self.to_render
        marks = {n: p @ m[:3, :3] + m[3, :3] for n, p in marks.items()}
        points = np.concatenate([p @ m[:3, :3] + m[3, :3] for p in posed.values()])
        region = head_region(points, marks, np.array([0.0, 1.0, 0.0]))  # render space: Y up
        return (lo, hi) if region is None else (region.min(0), region.max(0))

    def _posed(self, item: _Item, time: Usd.TimeCode, weights=None):
        world = self.poser.world_points(item.mesh.path, time, weights)
        pts = world @ self.to_render[:3, :3] + self.to_render[3, :3]
        normals = smooth_normals(pts, item.mesh.point_triangles)
        idx = item.mesh.corner_point
        return pts[idx].astype(np.float32), normals[idx].astype(np.float32)

    def pose(self, time: float, rest: bool = False) -> None:
        """Move the animated meshes to ``time`` (or to their rest shape) in place.

        Only meshes whose points changed since the last pose are sent to Mitsuba, and when
        none did (a held pose, a rest frame after a rest frame) the acceleration structure is
        not rebuilt at all: at review sample counts that rebuild is most of a frame's overhead.
        """
        tc = Usd.TimeCode(time)
        changed = False
        for item in self.items:
            if not item.animated:
                continue
            d = self.poser.deformers[item.mesh.path]
            weights = np.zeros(len(d.shapes.names)) if (rest and d.shapes) else None
            pts, normals = self._posed(item, tc, weights)
            if np.array_equal(self._last.get(item.key), pts):
                continue
            self._last[item.key] = pts
            for key in item.parts:
                self.params[f"{key}.vertex_positions"] = self._float(pts.ravel())
                self.params[f"{key}.vertex_normals"] = self._float(normals.ravel())
            changed = True
        if changed:
            self.params.update()

    def weights(self, time: float) -> dict[str, float]:
        """The animation's blendshape weights at ``time``, by shape name."""
        out: dict[str, float] = {}
        seen = set()
        for item in self.items:
            sq = self.poser.deformers[item.mesh.path].skel_query
            anim = sq.GetAnimQuery() if sq else None
            if not anim or str(anim.GetPrim().GetPath()) in seen:
                continue
            seen.add(str(anim.GetPrim().GetPath()))
            names = anim.GetBlendShapeOrder()
            values = anim.ComputeBlendShapeWeights(Usd.TimeCode(time)) or []
            out.update({str(n): float(v) for n, v in zip(names, values)})
        return out

    @property
    def name(self) -> str:
        return shot_name(self.path)

