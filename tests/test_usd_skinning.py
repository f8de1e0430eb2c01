"""The numpy blendshape + skinning evaluation equals UsdSkel.BakeSkinning."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from diviseme.measure.skinning import SkelPoser, smooth_normals

TOL = 1e-5


def _baked(stage: Usd.Stage, times: list[float]) -> dict[str, dict[float, np.ndarray]]:
    assert UsdSkel.BakeSkinning(stage.Traverse())
    out: dict[str, dict[float, np.ndarray]] = {}
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            attr = UsdGeom.Mesh(prim).GetPointsAttr()
            out[str(prim.GetPath())] = {t: np.array(attr.Get(t), dtype=np.float64) for t in times}
    return out


def _animated_stage() -> Usd.Stage:
    """A jaw that rotates, a face with two shapes (one with an in-between), own joint order."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    root = UsdSkel.Root.Define(stage, "/Head")
    UsdGeom.Xformable(root).AddTranslateOp().Set(Gf.Vec3d(3, -2, 1))
    UsdGeom.Xformable(root).AddRotateYOp().Set(30.0)
    skel = UsdSkel.Skeleton.Define(stage, "/Head/Skel")
    joints = ["root", "root/jaw"]
    skel.CreateJointsAttr(joints)
    bind = [Gf.Matrix4d(1), Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))]
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1),
                                                    Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1, 0))]))
    anim = UsdSkel.Animation.Define(stage, "/Head/Skel/Anim")
    anim.CreateJointsAttr(["root/jaw"])
    anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 1, 0)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)]))
    rot = anim.CreateRotationsAttr()
    anim.CreateBlendShapesAttr(["open", "round", "unused"])
    weights = anim.CreateBlendShapeWeightsAttr()
    for t in range(1001, 1011):
        angle = (t - 1001) * 4.0
        rot.Set(Vt.QuatfArray([Gf.Quatf(Gf.Rotation(Gf.Vec3d(1, 0, 0), angle).GetQuat())]), t)
        weights.Set(Vt.FloatArray([(t - 1001) / 9.0, 0.8 * np.sin(t), 0.3]), t)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    UsdGeom.Scope.Define(stage, "/Head/Geom")
    mesh = UsdGeom.Mesh.Define(stage, "/Head/Geom/Face")
    UsdGeom.Xformable(mesh).AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))  # ignored once skinned
    rng = np.random.default_rng(7)
    grid = np.array([(x, y, 0.1 * x * y) for y in range(4) for x in range(4)], dtype=np.float64)
    pts = grid + rng.normal(0, 0.01, grid.shape)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    quads = [(y * 4 + x, y * 4 + x + 1, y * 4 + x + 5, y * 4 + x + 4)
             for y in range(3) for x in range(3)]
    mesh.CreateFaceVertexCountsAttr([4] * len(quads))
    mesh.CreateFaceVertexIndicesAttr([i for q in quads for i in q])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointsAttr(["root/jaw", "root"])  # mesh-local order, reversed on purpose
    jaw_w = np.clip(1.5 - grid[:, 1], 0, 1)
    binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray([0, 1] * 16))
    binding.CreateJointWeightsPrimvar(False, 2).Set(
        Vt.FloatArray(np.stack([jaw_w, 1 - jaw_w], 1).ravel().tolist()))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0.5, 0, 0)))
    binding.CreateBlendShapesAttr(["open", "round"])
    targets = []
    for name, idx in (("open", list(range(16))), ("round", [5, 6, 9, 10])):
        shape = UsdSkel.BlendShape.Define(stage, f"/Head/Geom/Face/{name}")
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(
            rng.normal(0, 0.2, (len(idx), 3)).astype(np.float32)))
        shape.CreatePointIndicesAttr(idx)
        if name == "round":
            shape.CreateInbetween("half").SetOffsets(Vt.Vec3fArray.FromNumpy(
                rng.normal(0, 0.2, (len(idx), 3)).astype(np.float32)))
            shape.GetInbetween("half").SetWeight(0.4)
        targets.append(shape.GetPath())
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    return stage


def test_when_jaw_and_shapes_animate_then_points_equal_bake_skinning():
    stage = _animated_stage()
    # BakeSkinning samples at authored times only; between them USD interpolates its points.
    times = [1001.0, 1003.0, 1006.0, 1010.0]
    poser = SkelPoser(stage)
    face = "/Head/Geom/Face"
    mine = {t: poser.local_points(face, t) for t in times}
    rest = np.array(UsdGeom.Mesh(stage.GetPrimAtPath(face)).GetPointsAttr().Get(), np.float64)
    baked = _baked(stage, times)[face]
    for t in times:
        assert np.abs(mine[t] - baked[t]).max() < TOL, t
    # The pose really moves, so the comparison above is not trivially met.
    assert np.abs(baked[1010.0] - rest).max() > 0.3


def test_when_shared_blendshape_file_then_points_equal_bake_skinning(shared_data):
    src = Sdf.Layer.FindOrOpen(str(shared_data / "usd" / "blendshape-full-001.usda"))
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(src)
    stage = Usd.Stage.Open(layer)
    # USD only honours skel: properties where SkelBindingAPI is applied; the file predates that.
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh) or prim.IsA(UsdSkel.Skeleton):
            UsdSkel.BindingAPI.Apply(prim)
    times = [1.0, 12.0, 24.0, 36.0, 48.0]
    poser = SkelPoser(stage)
    mine = {p: {t: poser.local_points(p, t) for t in times} for p in poser.deformers}
    baked = _baked(stage, times)
    assert set(baked) == set(mine)
    for path in baked:
        for t in times:
            assert np.abs(mine[path][t] - baked[path][t]).max() < TOL, (path, t)
    mouth = baked["/BlendShapeTests/AnimatedBlendShapeRoot/Mouth"]
    assert np.abs(mouth[24.0] - mouth[1.0]).max() == pytest.approx(0.25, abs=1e-6)


def test_when_weights_given_explicitly_then_they_override_the_animation():
    stage = _animated_stage()
    poser = SkelPoser(stage)
    face = "/Head/Geom/Face"
    at_rest = poser.world_points(face, 1001.0, weights=np.zeros(2))
    posed = poser.world_points(face, 1001.0, weights=np.array([1.0, 0.0]))
    assert np.abs(at_rest - posed).max() > 0.05


def test_smooth_normals_of_a_flat_square_point_up():
    pts = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], dtype=np.float64)
    normals = smooth_normals(pts, np.array([(0, 1, 2), (0, 2, 3)]))
    assert np.allclose(normals, [(0, 0, 1)] * 4)


def test_when_the_sample_shot_is_baked_then_every_mesh_matches(repo_root):
    shot = repo_root / "sample_stages" / "shots" / "all-visemes" / "shot.usda"
    if not shot.is_file() or not (repo_root / "sample_stages" / "head" / "head.usdc").is_file():
        pytest.skip("sample head or shot not built yet (diviseme samples sample_stages)")
    from pxr import Gf

    stage = Usd.Stage.Open(str(shot))
    stage.SetEditTarget(stage.GetSessionLayer())  # the baked points never reach the files
    poser = SkelPoser(stage)
    times = [1001.0, 1017.0, 1049.0]
    moving = [p for p, d in poser.deformers.items() if d.skel_query is not None]
    mine = {p: {t: poser.local_points(p, t) for t in times} for p in moving}
    root = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    assert UsdSkel.BakeSkinning(UsdSkel.Root(root), Gf.Interval(times[0], times[-1]))
    for path in moving:
        attr = UsdGeom.Mesh(stage.GetPrimAtPath(path)).GetPointsAttr()
        for t in times:
            baked = np.array(attr.Get(t), dtype=np.float64)
            assert np.abs(mine[path][t] - baked).max() < TOL, (path, t)
    face = next(p for p in moving if p.endswith("/Face"))
    assert np.abs(mine[face][1017.0] - mine[face][1049.0]).max() > 0.1  # /A:/ vs /m/


@pytest.mark.parametrize("head", ["sample shot", "ICT-FaceKit"])
def test_the_blendshape_product_is_bit_for_bit_scipy_s_sparse_product(repo_root, shared_data,
                                                                      head):
    """Posing without importing scipy: the offsets' product in numpy adds each row's terms in
    the order a CSR product does, so the points are the very floats scipy.sparse gave: on the
    sample shot and on ICT-FaceKit's own head (its ARKit shapes on every part)."""
    from scipy import sparse

    from diviseme.render.scene import open_stage

    if head == "sample shot":
        stage = open_stage(repo_root / "sample_stages" / "shots" / "all-visemes" / "shot.usda")
    else:
        path = shared_data / "heads" / "ict-facekit" / "ict-arkit-parts.usdc"
        if not path.is_file():
            pytest.skip(f"the ICT-FaceKit head is not at {path}")
        stage = Usd.Stage.Open(str(path))
    shaped = [d for d in SkelPoser(stage).deformers.values() if d.shapes is not None]
    assert len(shaped) >= 3
    rng = np.random.default_rng(7)
    for deformer in shaped:
        m = deformer.shapes.matrix
        csr = sparse.csr_matrix((m.values, (m.rows, m.cols)), shape=m.shape)
        for _ in range(20):
            w = rng.random(m.shape[1]) * (rng.random(m.shape[1]) < 0.5)
            assert np.array_equal(m @ w, csr @ w)
        for col in range(m.shape[1]):
            assert np.array_equal(m.column(col), csr[:, [col]].toarray().ravel())
