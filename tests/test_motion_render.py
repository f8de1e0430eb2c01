"""Renders follow the head's joint motion: a golden frame of a tilted head, and the silhouette
moving where the joint rotation says it must."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from render_fixtures import assert_matches_golden

from diviseme.render.camera import project
from diviseme.render.frames import FrameRenderer, Settings
from diviseme.render.variants import choose

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
SAMPLE = REPO / "sample_stages" / "shots" / "living-head" / "input.json"
HEAD = REPO / "sample_stages" / "head" / "head.usdc"
GOLDEN = Path(__file__).resolve().parent / "golden" / "living-head.1030.exr"
W, H, SPP = 64, 48, 8
FRAME = 1030  # on the plateau of the tilt: the whole head rolled by max_angle
ROLL = 12.0  # degrees; max_angle of the test's parameters
FOCAL = 36.0  # mm: wider than the generated camera, so the whole head stays in frame


def _strong_tilt(path: Path) -> Path:
    """Motion parameters with one deterministic motion: a slow roll clamped at ROLL degrees
    (pitch, yaw and nods off), so the expected silhouette shift is plain sideways."""
    from diviseme.motion.parameters import default_motion_parameters

    params = json.loads(json.dumps(default_motion_parameters()))
    head = params["head_motion"]
    for axis in ("pitch", "yaw"):
        head["sway"][axis]["amplitude"] = 0.0
    head["sway"]["roll"] = {"amplitude": 10.0, "frequencies": [0.2]}
    head["nod"]["amplitude"] = 0.0
    head["max_angle"], head["max_speed"] = ROLL, 90.0
    path.write_text(json.dumps(params))
    return path


def _shot(folder: Path, name: str, params: Path, *extra: str) -> Path:
    from pxr import Usd, UsdGeom

    from diviseme.console.generate import main as generate

    out = folder / f"{name}.usda"
    rc = generate([str(SAMPLE), "--head", str(HEAD), "-o", str(out), "-q", "--seed", "3",
                   "--expressiveness", "2", "--no-blinks", "--motion-parameters", str(params),
                   *extra])
    assert rc == 0
    stage = Usd.Stage.Open(str(out))
    UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")).GetFocalLengthAttr().Set(FOCAL)
    stage.GetRootLayer().Save()
    return out


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    if not (SAMPLE.is_file() and HEAD.is_file()):
        pytest.skip("sample head or living-head input not built yet (diviseme samples)")
    folder = tmp_path_factory.mktemp("living")
    params = _strong_tilt(folder / "tilt.json")
    choice = choose()
    out = {}
    for name, extra in (("moving", ()), ("still", ("--no-head-motion",))):
        r = FrameRenderer(_shot(folder, name, params, *extra), Settings(W, H, SPP, threads=1),
                          choice)
        out[name] = (r, r.render(FRAME)[0]["RGBA"])
    return out, choice


def _centroid(alpha: np.ndarray) -> np.ndarray:
    ys, xs = np.mgrid[0:alpha.shape[0], 0:alpha.shape[1]]
    return np.array([(alpha * xs).sum(), (alpha * ys).sum()]) / alpha.sum()


def _expected_shift(moving: FrameRenderer, still: FrameRenderer) -> np.ndarray:
    """Pixel shift of the skull's centre under the head joint's skinning transform, as UsdSkel
    computes it from the layer's joint rotations (independent of the renderer's posing), and
    the image row of the head joint: above it the picture is what the head joint carries."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = moving.shot.stage
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/World/Head")), Usd.TraverseInstanceProxies())
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Head/Skel"))
    query = cache.GetSkelQuery(skel)
    order = [str(j) for j in query.GetJointOrder()]
    time = Usd.TimeCode(FRAME)
    xform = np.array(query.ComputeSkinningTransforms(time)[order.index("root/neck/head")])
    to_world = np.array(UsdGeom.Xformable(skel).ComputeLocalToWorldTransform(time))
    rest = still.shot.poser.world_points("/World/Head/Geom/Face", FRAME)
    joints = [str(j) for j in skel.GetJointsAttr().Get()]
    bind = np.array(skel.GetBindTransformsAttr().Get()[joints.index("root/neck/head")])
    pivot = (bind @ to_world)[3, :3]  # the head joint at rest, in world space
    skull = rest[rest[:, 1] > pivot[1]]  # what the head joint carries, not the shoulders
    centre = np.append(0.5 * (skull.min(0) + skull.max(0)), 1.0)
    moved = centre @ np.linalg.inv(to_world) @ xform @ to_world
    render = moving.shot.to_render
    pts = np.stack([centre[:3], moved[:3], pivot]) @ render[:3, :3] + render[3, :3]
    px = project(moving.shot.view, pts, W, H)
    return px[1] - px[0], int(px[2, 1])


def test_the_frame_holds_a_strong_tilt_and_the_same_face_as_the_still_head(renders):
    from diviseme.motion.head_motion import rotation_angles

    (moving, _), (still, _) = renders[0]["moving"], renders[0]["still"]
    anim = moving.shot.stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim")
    rotations = np.array(anim.GetAttribute("rotations").Get(FRAME))
    assert rotation_angles(rotations).sum() == pytest.approx(ROLL, abs=0.01)
    still_anim = still.shot.stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim")
    assert not still_anim.GetAttribute("rotations").HasAuthoredValue()
    # only the joints differ: the blendshape weights of the two shots are the same
    assert moving.shot.weights(FRAME) == still.shot.weights(FRAME)


def test_when_the_joint_rotations_are_removed_then_the_silhouette_moves_back(renders):
    (moving, tilted), (still, upright) = renders[0]["moving"], renders[0]["still"]
    for rgba in (tilted, upright):  # the whole head in frame, so the centroid is the head's
        alpha = rgba[..., 3]
        assert max(alpha[0].max(), alpha[-1].max(), alpha[:, 0].max(), alpha[:, -1].max()) == 0
    expected, row = _expected_shift(moving, still)
    assert 0 < row < H
    # the skull's silhouette: the rows above the head joint (the shoulders stay put)
    shift = _centroid(tilted[:row, :, 3]) - _centroid(upright[:row, :, 3])
    direction = expected / np.linalg.norm(expected)
    assert np.linalg.norm(expected) > 1.0, expected
    assert shift @ direction > 1.0, (shift, expected)  # pixels along the expected direction
    assert shift @ direction / np.linalg.norm(shift) > 0.9, (shift, expected)
    # and the picture changed well beyond sampling noise
    assert np.abs(tilted - upright).max(axis=2).mean() > 0.02


def test_the_tilted_head_matches_the_golden_image(renders):
    import OpenImageIO as oiio

    out, choice = renders
    tilted = out["moving"][1]
    if os.environ.get("DIVISEME_UPDATE_GOLDEN"):
        with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION},
                          {"RGBA": tilted.astype(np.float16)}) as f:
            f.write(str(GOLDEN))
    ref = oiio.ImageBuf(str(GOLDEN)).get_pixels(oiio.FLOAT)
    # made with llvm_ad_rgb at 8 spp; compared within another seed's sampling noise
    assert_matches_golden(tilted, ref)
    # the golden is of the tilted head, not of the upright one
    with pytest.raises(AssertionError, match="differs from the golden"):
        assert_matches_golden(out["still"][1], ref)
