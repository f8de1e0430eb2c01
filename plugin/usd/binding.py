"""Finding a head's SkelRoot, Skeleton and blendshapes, and binding the database's AUs to them.

Each skinned mesh is bound through its own ``skel:blendShapes`` and ``skel:blendShapeTargets``.
A shape is known by its BlendShape prim's name; DCC exporters give each mesh unique tokens
for shared names (Blender: ``jawOpen`` on the face, ``jawOpen2`` on the tongue, ``jawOpen3``
on the teeth), so one shape of a mapping becomes every token that targets a prim of that
name, and the animation drives each mesh that has it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from ..database import Database
from ..errors import StageError
from .baked_mapping import baked_from
from .mapping import Mapping, ShapeMap, load_mapping, mappable_names
from .open_stage import open_stage
from .schema import AU_NAME as AU_NAME_ATTR
from .schema import LANDMARK_NAMES, LANDMARKS_API, MOUTH_PART_LANDMARKS

ARKIT_HINT_SHAPES = ("jawOpen", "mouthFunnel", "mouthPucker", "mouthClose")

__all__ = ["HeadBinding", "MeshShapes", "open_stage", "find_heads", "bind_head", "binding_for",
           "mappable_names", "used_action_units"]


def where_of(path: str | Path | None, prim: Sdf.Path | str | None = None) -> str:
    """``file <prim>`` as USD tools write it, or either part alone."""
    parts = [str(p) for p in (path,) if p]
    if prim:
        parts.append(f"<{prim}>")
    return " ".join(parts) or "stage"


def used_action_units(db: Database) -> list[str]:
    """The AUs the database's vowel centres and transitions use, in database order."""
    used = {e.action_unit for e in db.vowel_centres.values()}
    used |= {e.action_unit for e in db.transitions.values()}
    return [name for name in db.au_names if name in used]


@dataclass(frozen=True)
class MeshShapes:
    """One skinned mesh's blendshapes: its tokens and the BlendShape prim each one targets."""

    mesh: Sdf.Path
    tokens: tuple[str, ...]  # skel:blendShapes
    shapes: tuple[str, ...]  # the BlendShape prim name of each token (the token when unresolved)
    points: int = 0
    landmarked: bool = False

    def tokens_of(self, name: str) -> list[str]:
        """This mesh's tokens for the shape ``name``: by prim name, else the token itself."""
        found = [t for t, s in zip(self.tokens, self.shapes) if s == name]
        return found or [t for t in self.tokens if t == name]


@dataclass(frozen=True)
class HeadBinding:
    """Where a head keeps what the animation binds to."""

    file: str | None
    skel_root: Sdf.Path
    skeleton: Sdf.Path
    meshes: tuple[Sdf.Path, ...]
    shapes: tuple[str, ...]  # every shape (BlendShape prim name) of the bound meshes, first seen first
    au_shapes: dict[str, str] = field(default_factory=dict)  # diviseme:au:name -> shape name
    mesh_shapes: tuple[MeshShapes, ...] = ()
    skeleton_has_binding_api: bool = True
    default_prim: str = ""
    meters_per_unit: float = 0.01
    up_axis: str = "Y"
    # a baked head's record of its mapping: (name, head-motion joint -> names); see baked_mapping
    baked: tuple[str, dict[str, tuple[str, ...]]] | None = None

    @property
    def where(self) -> str:
        return where_of(self.file, self.skel_root)

    @property
    def face_mesh(self) -> MeshShapes | None:
        """The mesh with face landmarks, else the largest mesh that has blendshapes."""
        marked = [m for m in self.mesh_shapes if m.landmarked]
        pool = marked or list(self.mesh_shapes)
        return max(pool, key=lambda m: m.points) if pool else None

    @property
    def shape_labels(self) -> list[str]:
        """Each shape as a message names it: ``name``, or ``token (name)`` when no token is it."""
        labels: dict[str, str] = {}
        for mesh in self.mesh_shapes:
            for token, name in zip(mesh.tokens, mesh.shapes):
                if token == name or name not in labels:
                    labels[name] = name if token == name else f"{token} ({name})"
        return list(labels.values()) or list(self.shapes)

    def tokens_of(self, name: str) -> list[str]:
        """Every animation token that drives the shape ``name`` on some mesh, first seen first.

        ``name`` is a BlendShape prim name (every mesh's token for it) or one mesh's own,
        possibly suffixed, token (that token alone).
        """
        seen: dict[str, None] = {}
        for mesh in self.mesh_shapes:
            for token in mesh.tokens_of(name):
                seen.setdefault(token, None)
        if not seen and not self.mesh_shapes and name in self.shapes:
            seen[name] = None
        return list(seen)

    def _expanded(self, mapping: Mapping) -> Mapping:
        """The mapping with each shape replaced by the tokens that drive it on every mesh."""
        targets = {au: tuple((token, gain) for shape, gain in pairs
                             for token in self.tokens_of(shape))
                   for au, pairs in mapping.targets.items()}
        return replace(mapping, targets=targets)

    def received(self, shape_map: ShapeMap, aus: list[str]) -> dict[str, list[str]]:
        """Mesh path -> the AUs of ``aus`` that reach one of its shapes through ``shape_map``."""
        column = {t: i for i, t in enumerate(shape_map.shape_names)}
        out = {}
        for mesh in self.mesh_shapes:
            cols = [column[t] for t in mesh.tokens if t in column]
            out[str(mesh.mesh)] = [au for au in aus if au in shape_map.au_names and cols and
                                   np.any(shape_map.gains[shape_map.au_names.index(au), cols])]
        return out

    def _check_face(self, shape_map: ShapeMap, required: list[str]) -> ShapeMap:
        face = self.face_mesh
        if face is None or not required:
            return shape_map
        received = self.received(shape_map, required)
        if received.get(str(face.mesh)):
            return shape_map
        lines = "; ".join(f"<{mesh}> {len(aus)} ({_listed(aus, 4) if aus else 'none'})"
                          for mesh, aus in received.items())
        raise StageError(
            f"the face mesh <{face.mesh}> gets none of the {len(required)} mouth action units "
            f"({shape_map.source}), so the face would not move. Mouth AUs each mesh receives: "
            f"{lines}. Name the face's BlendShapes as the mapping does (its shapes: "
            f"{_listed(face.shapes, 8)}), or give a mapping that names them", self.where)

    def shape_map(self, au_names: list[str], required: list[str],
                  mapping: Mapping | None = None) -> ShapeMap:
        """The AU -> shape gains for this head, or a StageError saying what is missing."""
        if mapping is not None:
            from .mapping_names import resolve_names

            mapping = resolve_names(mapping, self).mapping  # the head's spelling, fallbacks
            absent = [s for s in mapping.shapes() if not self.tokens_of(s)]
            mapping = _without(mapping, [s for s in absent if s in mapping.optional])
            absent = [s for s in absent if s not in mapping.optional]
            if absent:
                raise StageError(
                    f"mapping {mapping.name!r} names {len(absent)} blendshape(s) that head "
                    f"{self.where} does not have: {', '.join(absent)}; its blendshapes: "
                    f"{_listed(self.shape_labels)}", mapping.where)
            unmapped = [au for au in required if not mapping.targets.get(au)]
            if unmapped:
                raise StageError(
                    f"mapping {mapping.name!r} leaves {len(unmapped)} action unit(s) the "
                    f"database uses unmapped: {', '.join(unmapped)}", mapping.where)
            shape_map = ShapeMap.from_mapping(self._expanded(mapping), au_names,
                                              f"mapping {mapping.name}")
            return self._check_face(shape_map, required)
        shape_of: dict[str, str] = {}
        for au in au_names:
            if au in self.au_shapes:
                shape_of[au] = self.au_shapes[au]
            elif self.tokens_of(au):
                shape_of[au] = au
        missing = [au for au in required if au not in shape_of]
        if missing:
            hint = ""
            if any(s in self.shapes for s in ARKIT_HINT_SHAPES):
                hint = " Its shapes look like ARKit's: try --mapping arkit."
            raise StageError(
                f"head is missing {len(missing)} of the {len(required)} action units the "
                f"database uses: {', '.join(missing)}. Name blendshapes after them, apply "
                f"DivisemeActionUnitAPI with {AU_NAME_ATTR} to the head's shapes, or give "
                f"--mapping FILE. Its blendshapes: {_listed(self.shape_labels)}.{hint}", self.where)
        source = "DivisemeActionUnitAPI" if any(au in self.au_shapes for au in shape_of) else "names"
        present = [au for au in au_names if au in shape_of]
        identity = Mapping.identity(present, shape_of, source)
        if self.baked is not None and source == "DivisemeActionUnitAPI":
            # the shapes a bake made: their mapping's name and joint names still apply
            source = f"DivisemeActionUnitAPI, baked from mapping {self.baked[0]}"
            identity = Mapping(self.baked[0], identity.targets, source, identity.optional,
                               self.baked[1])
        identity = self._expanded(identity)
        return self._check_face(ShapeMap.from_mapping(identity, au_names, source), required)


def _without(mapping: Mapping, shapes: list[str]) -> Mapping:
    """The mapping less the (optional) ``shapes`` a head lacks."""
    if not shapes:
        return mapping
    targets = {au: tuple(p for p in pairs if p[0] not in shapes)
               for au, pairs in mapping.targets.items()}
    return replace(mapping, targets=targets)


def _listed(names, limit: int = 12) -> str:
    names = list(names)
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


def _mesh_shapes(mesh: Usd.Prim) -> list[tuple[str, Sdf.Path | None]]:
    binding = UsdSkel.BindingAPI(mesh)
    names = binding.GetBlendShapesAttr().Get() or []
    targets = binding.GetBlendShapeTargetsRel().GetTargets() if binding.GetBlendShapeTargetsRel() else []
    return [(str(n), targets[i] if i < len(targets) else None) for i, n in enumerate(names)]


def binding_for(stage: Usd.Stage, root: Usd.Prim, file: str | None) -> HeadBinding:
    meshes, shapes, au_shapes, skeleton, per_mesh = [], {}, {}, None, []
    for prim in Usd.PrimRange(root):
        if not prim.IsA(UsdGeom.PointBased):
            continue
        pairs = _mesh_shapes(prim)
        if not pairs:
            continue
        meshes.append(prim.GetPath())
        tokens, names = [], []
        for token, target in pairs:
            shape_prim = stage.GetPrimAtPath(target) if target is not None else None
            name = shape_prim.GetName() if shape_prim else token
            tokens.append(token)
            names.append(name)
            shapes.setdefault(name, None)
            attr = shape_prim.GetAttribute(AU_NAME_ATTR) if shape_prim else None
            au = attr.Get() if attr else None
            if au:
                au_shapes.setdefault(str(au), name)
        points = UsdGeom.PointBased(prim).GetPointsAttr().Get()
        per_mesh.append(MeshShapes(prim.GetPath(), tuple(tokens), tuple(names),
                                   len(points) if points is not None else 0,
                                   _face_landmarked(prim)))
        skel = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
        if skeleton is None and skel:
            skeleton = skel.GetPrim()
    if not meshes:
        raise StageError(
            "no mesh under this SkelRoot has AU blendshapes (skel:blendShapes with "
            "skel:blendShapeTargets)", where_of(file, root.GetPath()))
    if skeleton is None:
        skeleton = next((p for p in Usd.PrimRange(root) if p.IsA(UsdSkel.Skeleton)), None)
    if skeleton is None:
        raise StageError("the SkelRoot has no Skeleton for the animation to bind to "
                         "(UsdSkel drives blendshapes through a Skeleton's skel:animationSource)",
                         where_of(file, root.GetPath()))
    default = stage.GetDefaultPrim()
    top = root.GetPath().GetPrefixes()[0]
    return HeadBinding(
        file=file,
        skel_root=root.GetPath(),
        skeleton=skeleton.GetPath(),
        meshes=tuple(meshes),
        shapes=tuple(shapes),
        au_shapes=au_shapes,
        mesh_shapes=tuple(per_mesh),
        skeleton_has_binding_api=skeleton.HasAPI(UsdSkel.BindingAPI),
        default_prim=default.GetName() if default else top.name,
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        up_axis=str(UsdGeom.GetStageUpAxis(stage)),
        baked=baked_from(root),
    )


def find_heads(stage: Usd.Stage, file: str | None = None,
               skel_root: str | None = None) -> list[Usd.Prim]:
    """The SkelRoots that may be heads: ``skel_root`` alone, else the default prim's, else all."""
    if skel_root:
        prim = stage.GetPrimAtPath(skel_root)
        if not prim or not prim.IsA(UsdSkel.Root):
            raise StageError("not a SkelRoot prim", where_of(file, skel_root))
        return [prim]
    roots = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    if not roots:
        raise StageError("no SkelRoot found: a head is a UsdSkel SkelRoot holding a Skeleton and "
                         "meshes whose skel:blendShapes are its action units", file)
    default = stage.GetDefaultPrim()
    if default:
        under = [r for r in roots if r.GetPath().HasPrefix(default.GetPath())]
        roots = under + [r for r in roots if r not in under]
    return roots


def bind_head(path: str | Path, au_names: list[str], required: list[str] | None = None,
              mapping: Mapping | str | Path | None = None,
              skel_root: str | None = None,
              stage: Usd.Stage | None = None) -> tuple[HeadBinding, ShapeMap]:
    """Open a head and bind the AUs ``au_names`` to its shapes; ``required`` must all bind.

    ``stage`` is the head at ``path`` when the caller has it open already.

    Of several SkelRoots the first that can take the animation is used. When none can, the
    first rig whose shapes do not fit is reported (its missing AUs or shapes), else the
    first structural problem (no Skeleton, no blendshapes).
    """
    file = str(path)
    if stage is None:
        stage = open_stage(path)
    if mapping is not None and not isinstance(mapping, Mapping):
        mapping = load_mapping(mapping, au_names)
    required = list(au_names) if required is None else list(required)
    structural: list[StageError] = []
    unbound: list[StageError] = []  # a usable rig whose shapes do not fit: the telling error
    for root in find_heads(stage, file, skel_root):
        try:
            binding = binding_for(stage, root, file)
        except StageError as exc:
            structural.append(exc)
            continue
        try:
            return binding, binding.shape_map(au_names, required, mapping)
        except StageError as exc:
            unbound.append(exc)
    raise (unbound or structural)[0]


def _face_landmarked(prim) -> bool:
    """The mesh names the face's landmarks (not only a tongue's or teeth's point)."""
    if not prim.HasAPI(LANDMARKS_API):
        return False
    names = set(prim.GetAttribute(LANDMARK_NAMES).Get() or [])
    return not names or not names <= set(MOUTH_PART_LANDMARKS)
