"""Finding a head's SkelRoot, Skeleton and blendshapes, and binding the database's AUs to them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pxr import Sdf, Usd, UsdGeom, UsdSkel

from ..database import Database
from ..errors import StageError
from .mapping import Mapping, ShapeMap, load_mapping
from .open_stage import open_stage
from .schema import AU_NAME as AU_NAME_ATTR

ARKIT_HINT_SHAPES = ("jawOpen", "mouthFunnel", "mouthPucker", "mouthClose")

__all__ = ["HeadBinding", "open_stage", "find_heads", "bind_head", "used_action_units"]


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
class HeadBinding:
    """Where a head keeps what the animation binds to."""

    file: str | None
    skel_root: Sdf.Path
    skeleton: Sdf.Path
    meshes: tuple[Sdf.Path, ...]
    shapes: tuple[str, ...]  # every skel:blendShapes name of the bound meshes, first seen first
    au_shapes: dict[str, str] = field(default_factory=dict)  # diviseme:au:name -> shape name
    skeleton_has_binding_api: bool = True
    default_prim: str = ""
    meters_per_unit: float = 0.01
    up_axis: str = "Y"

    @property
    def where(self) -> str:
        return where_of(self.file, self.skel_root)

    def shape_map(self, au_names: list[str], required: list[str],
                  mapping: Mapping | None = None) -> ShapeMap:
        """The AU -> shape gains for this head, or a StageError saying what is missing."""
        if mapping is not None:
            absent = [s for s in mapping.shapes() if s not in self.shapes]
            if absent:
                raise StageError(
                    f"mapping {mapping.name!r} names {len(absent)} blendshape(s) that head "
                    f"{self.where} does not have: {', '.join(absent)}; its blendshapes: "
                    f"{_listed(self.shapes)}", mapping.where)
            unmapped = [au for au in required if not mapping.targets.get(au)]
            if unmapped:
                raise StageError(
                    f"mapping {mapping.name!r} leaves {len(unmapped)} action unit(s) the "
                    f"database uses unmapped: {', '.join(unmapped)}", mapping.where)
            return ShapeMap.from_mapping(mapping, au_names, f"mapping {mapping.name}")
        shape_of: dict[str, str] = {}
        for au in au_names:
            if au in self.au_shapes:
                shape_of[au] = self.au_shapes[au]
            elif au in self.shapes:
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
                f"--mapping FILE. Its blendshapes: {_listed(self.shapes)}.{hint}", self.where)
        source = "DivisemeActionUnitAPI" if any(au in self.au_shapes for au in shape_of) else "names"
        present = [au for au in au_names if au in shape_of]
        return ShapeMap.from_mapping(Mapping.identity(present, shape_of, source), au_names, source)


def _listed(names, limit: int = 12) -> str:
    names = list(names)
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


def _mesh_shapes(mesh: Usd.Prim) -> list[tuple[str, Sdf.Path | None]]:
    binding = UsdSkel.BindingAPI(mesh)
    names = binding.GetBlendShapesAttr().Get() or []
    targets = binding.GetBlendShapeTargetsRel().GetTargets() if binding.GetBlendShapeTargetsRel() else []
    return [(str(n), targets[i] if i < len(targets) else None) for i, n in enumerate(names)]


def _binding_for(stage: Usd.Stage, root: Usd.Prim, file: str | None) -> HeadBinding:
    meshes, shapes, au_shapes, skeleton = [], {}, {}, None
    for prim in Usd.PrimRange(root):
        if not prim.IsA(UsdGeom.PointBased):
            continue
        pairs = _mesh_shapes(prim)
        if not pairs:
            continue
        meshes.append(prim.GetPath())
        for name, target in pairs:
            shapes.setdefault(name, None)
            shape_prim = stage.GetPrimAtPath(target) if target is not None else None
            attr = shape_prim.GetAttribute(AU_NAME_ATTR) if shape_prim else None
            au = attr.Get() if attr else None
            if au:
                au_shapes.setdefault(str(au), name)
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
        skeleton_has_binding_api=skeleton.HasAPI(UsdSkel.BindingAPI),
        default_prim=default.GetName() if default else top.name,
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        up_axis=str(UsdGeom.GetStageUpAxis(stage)),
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
            binding = _binding_for(stage, root, file)
        except StageError as exc:
            structural.append(exc)
            continue
        try:
            return binding, binding.shape_map(au_names, required, mapping)
        except StageError as exc:
            unbound.append(exc)
    raise (unbound or structural)[0]
