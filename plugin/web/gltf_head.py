"""A shot's speaking head as glTF 2.0: meshes, morph targets, skin, PBR materials, per-frame animation.

glTF is metres and +Y up. Every vertex, joint and camera goes through one conversion ``C``
(the stage's metersPerUnit and upAxis after the skeleton's own transform); joints are
conjugated by it (``C L C^-1``) so skinning in glTF equals UsdSkel's, converted. The
animation samples UsdSkel at every frame with STEP interpolation, so the value at a frame's
time is that frame's, exactly; a player shows frame ``i`` at any time in ``[i/fps, (i+1)/fps)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel
from scipy.spatial.transform import Rotation

from .. import __version__
from ..errors import StageError
from ..measure.skinning import SkelPoser
from .gltf_buffer import GltfDocument
from .gltf_materials import MaterialTable
from .gltf_mesh import add_mesh, read_geometry

__all__ = ["HeadGltf", "head_gltf", "stage_to_gltf", "skeleton_of"]


@dataclass
class HeadGltf:
    """The GLB bytes and what a player or a test needs to know about them."""

    glb: bytes
    meshes: dict[str, list[str]]  # glTF mesh name -> its morph target names (animation tokens)
    joints: list[str]
    frames: list[int]
    notes: list[str] = field(default_factory=list)
    #: what live mode needs to pose joints from streamed rotations (q_rest * q_motion in USD):
    #: each joint's rest rotation and the stage-to-glTF rotation, as glTF (x, y, z, w)
    skeleton: dict = field(default_factory=dict)


def _column(matrix) -> np.ndarray:
    """A Gf (row-vector) matrix as a column-vector numpy 4x4."""
    return np.array(matrix, dtype=np.float64).reshape(4, 4).T


def stage_to_gltf(stage: Usd.Stage) -> np.ndarray:
    """Stage units and up axis to glTF's metres and +Y (column 4x4)."""
    scale = float(UsdGeom.GetStageMetersPerUnit(stage))
    m = np.eye(4) * scale
    m[3, 3] = 1.0
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:  # (x, y, z) -> (x, z, -y)
        m[:3, :3] = scale * np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=np.float64)
    return m


def skeleton_of(stage: Usd.Stage, anim: Usd.Prim) -> tuple[Usd.Prim, Usd.Prim]:
    """The Skeleton the animation drives and the SkelRoot above it."""
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Skeleton):
            rel = UsdSkel.BindingAPI(prim).GetAnimationSourceRel()
            if rel and anim.GetPath() in rel.GetTargets():
                root = prim.GetParent()
                while root and not root.IsA(UsdSkel.Root):
                    root = root.GetParent()
                if root and root.IsA(UsdSkel.Root):
                    return prim, root
                raise StageError("the skeleton that plays the speech is not under a SkelRoot",
                                 str(prim.GetPath()))
    raise StageError("no Skeleton has this animation as skel:animationSource, so no head plays "
                     "it; give a shot made by diviseme generate, say or sync", str(anim.GetPath()))


def _similarity(matrix: np.ndarray, where: str) -> None:
    linear = matrix[:3, :3]
    gram = linear.T @ linear
    if not np.allclose(gram, np.eye(3) * gram[0, 0], rtol=1e-5, atol=1e-9 * max(gram[0, 0], 1e-30)):
        raise StageError("the skeleton's world transform scales unevenly or shears; glTF joints "
                         "cannot carry that. Apply the scale to the points", where)


def _trs_many(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translations, unit quaternions (x, y, z, w) and scales of column 4x4s without shear."""
    linear = matrices[:, :3, :3]
    scale = np.linalg.norm(linear, axis=1)
    scale[:, 0] *= np.where(np.linalg.det(linear) < 0, -1.0, 1.0)
    rotation = Rotation.from_matrix(linear / np.where(scale == 0, 1.0, scale)[:, None, :]).as_quat()
    return matrices[:, :3, 3].copy(), rotation / np.linalg.norm(rotation, axis=1, keepdims=True), scale


def _trs(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t, r, s = _trs_many(matrix[None])
    return t[0], r[0], s[0]


def _node_trs(node: dict, matrix: np.ndarray) -> dict:
    t, r, s = _trs(matrix)
    if np.any(np.abs(t) > 0):
        node["translation"] = [float(v) for v in t]
    if not np.allclose(r, [0, 0, 0, 1]):
        node["rotation"] = [float(v) for v in r]
    if not np.allclose(s, 1):
        node["scale"] = [float(v) for v in s]
    return node


def _add_camera(doc: GltfDocument, stage: Usd.Stage, convert: np.ndarray, time: Usd.TimeCode) -> None:
    cameras = [p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
    if len(cameras) != 1:
        return
    cam = UsdGeom.Camera(cameras[0]).GetCamera(time)
    near, far = cam.clippingRange.min, cam.clippingRange.max
    scale = float(UsdGeom.GetStageMetersPerUnit(stage))
    index = doc.add("cameras", {"type": "perspective", "name": cameras[0].GetName(), "perspective": {
        "yfov": float(2 * np.arctan(cam.verticalAperture / (2 * cam.focalLength))),
        "aspectRatio": float(cam.horizontalAperture / cam.verticalAperture),
        "znear": float(max(near * scale, 1e-4)), "zfar": float(max(far, near * 2) * scale)}})
    matrix = convert @ _column(UsdGeom.Xformable(cameras[0]).ComputeLocalToWorldTransform(time))
    matrix[:3, :3] /= np.linalg.norm(matrix[:3, :3], axis=0)
    node = doc.add("nodes", _node_trs({"name": cameras[0].GetName(), "camera": index}, matrix))
    doc.json["scenes"][0]["nodes"].append(node)


def head_gltf(stage: Usd.Stage, anim: Usd.Prim, frames: list[int], fps: float) -> HeadGltf:
    """The head that ``anim`` drives in ``stage``, animated over ``frames`` at ``fps``."""
    skeleton, root = skeleton_of(stage, anim)
    start = Usd.TimeCode(frames[0])
    convert = stage_to_gltf(stage)
    skel_world = convert @ _column(UsdGeom.Xformable(skeleton).ComputeLocalToWorldTransform(start))
    _similarity(skel_world, str(skeleton.GetPath()))
    inverse = np.linalg.inv(skel_world)
    doc = GltfDocument(f"diviseme {__version__}")
    materials = MaterialTable(doc)
    poser = SkelPoser(stage)
    skel_query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(skeleton))
    joints = [str(j) for j in skel_query.GetJointOrder()]
    parents = list(UsdSkel.Topology(skel_query.GetJointOrder()).GetParentIndices())

    joint_nodes = []
    local = [skel_world @ _column(m) @ inverse for m in skel_query.ComputeJointLocalTransforms(start)]
    for name, matrix in zip(joints, local):
        joint_nodes.append(doc.add("nodes", _node_trs({"name": name.split("/")[-1]}, matrix)))
    for j, parent in enumerate(parents):
        if parent >= 0:
            doc.json["nodes"][joint_nodes[parent]].setdefault("children", []).append(joint_nodes[j])
        else:
            doc.json["scenes"][0]["nodes"].append(joint_nodes[j])
    binds = [skel_world @ np.linalg.inv(_column(m)) @ inverse
             for m in (skel_query.GetJointWorldBindTransforms() or [])]
    skin = None
    if len(binds) == len(joints) and joints:
        ibm = np.array([b.T.reshape(16) for b in binds], dtype=np.float32)  # glTF is column-major
        skin = doc.add("skins", {"joints": joint_nodes, "inverseBindMatrices": doc.accessor(ibm),
                                 "name": skeleton.GetName()})

    mesh_targets: dict[str, list[str]] = {}
    weight_nodes = []  # (node, deformer)
    notes = materials.notes
    for prim in Usd.PrimRange(root):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        purpose = UsdGeom.Imageable(prim).ComputePurpose()
        if purpose in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy) or \
                UsdGeom.Imageable(prim).ComputeVisibility(start) == UsdGeom.Tokens.invisible:
            continue
        deformer = poser.deformers.get(str(prim.GetPath()))
        skinned = deformer is not None and deformer.skinned and skin is not None
        if skinned:
            to_gltf = skel_world @ deformer.geom_bind.T
        else:
            to_gltf = convert @ _column(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(start))
        geometry = read_geometry(prim, to_gltf, start)
        n_points = len(UsdGeom.Mesh(prim).GetPointsAttr().Get(start) or [])
        if deformer is not None and deformer.shapes is not None and \
                any(len(b) > 2 for b in deformer.shapes.breaks):
            notes.append(f"{prim.GetPath()}: in-between shapes are exported at their primary only")
        mesh, names = add_mesh(doc, geometry, deformer, to_gltf, materials, n_points)
        node = {"name": prim.GetName(), "mesh": mesh}
        if skinned:
            node["skin"] = skin
        index = doc.add("nodes", node)
        doc.json["scenes"][0]["nodes"].append(index)
        mesh_targets[prim.GetName()] = names
        if names:
            weight_nodes.append((index, deformer))
    if not mesh_targets:
        raise StageError("the head has no visible mesh to export", str(root.GetPath()))
    _add_camera(doc, stage, convert, start)
    _add_animation(doc, skel_query, frames, fps, skel_world, inverse, joint_nodes, weight_nodes)
    return HeadGltf(doc.glb(), mesh_targets, joints, list(frames), notes,
                    _live_skeleton(skeleton, joints, skel_world, inverse))


def _live_skeleton(skeleton: Usd.Prim, joints: list[str], skel_world: np.ndarray,
                   inverse: np.ndarray) -> dict:
    rest = UsdSkel.Skeleton(skeleton).GetRestTransformsAttr().Get()
    if not joints or rest is None or len(rest) != len(joints):
        return {}
    _, rotations, _ = _trs_many(np.array([skel_world @ _column(m) @ inverse for m in rest]))
    linear = skel_world[:3, :3] / np.linalg.norm(skel_world[:3, 0])
    axis = Rotation.from_matrix(linear).as_quat()
    return {"rest_rotations": {name.split("/")[-1]: [float(v) for v in q]
                               for name, q in zip(joints, rotations)},
            "axis": [float(v) for v in axis]}


def _add_animation(doc, skel_query, frames, fps, skel_world, inverse, joint_nodes, weight_nodes) -> None:
    times = (np.arange(len(frames)) / float(fps)).astype(np.float32)
    anim = skel_query.GetAnimQuery()
    samplers, channels = [], []
    time_accessor = doc.accessor(times, bounds=True)

    def channel(node: int, path: str, values: np.ndarray) -> None:
        samplers.append({"input": time_accessor, "interpolation": "STEP",
                         "output": doc.accessor(values.astype(np.float32))})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})

    for node, deformer in weight_nodes:
        values = np.array([deformer.shape_weights(Usd.TimeCode(f)) for f in frames], dtype=np.float64)
        channel(node, "weights", values.reshape(-1))
    if joint_nodes:
        local = np.array([[_column(m) for m in skel_query.ComputeJointLocalTransforms(Usd.TimeCode(f))]
                          for f in frames])  # (frames, joints, 4, 4)
        converted = skel_world @ local.reshape(-1, 4, 4) @ inverse
        t, r, s = (a.reshape(len(frames), len(joint_nodes), -1) for a in _trs_many(converted))
        for j, node in enumerate(joint_nodes):
            q = r[:, j]
            flip = np.concatenate([[1.0], np.sign(np.sum(q[1:] * q[:-1], axis=1))])
            q = q * np.cumprod(np.where(flip == 0, 1.0, flip))[:, None]  # no sign jumps
            channel(node, "rotation", q)
            if np.ptp(t[:, j], axis=0).max() > 0:
                channel(node, "translation", t[:, j])
            if np.ptp(s[:, j], axis=0).max() > 0:
                channel(node, "scale", s[:, j])
    if channels and anim is not None:
        doc.add("animations", {"name": "speech", "samplers": samplers, "channels": channels})
