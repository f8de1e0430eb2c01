"""The committed sample head and shot render, and the mouth moves where the phonemes say."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from diviseme.render.camera import project
from diviseme.render.frames import FrameRenderer, Settings
from diviseme.render.scene import shot_name
from diviseme.render.variants import choose

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
SHOT = REPO / "sample_stages" / "shots" / "all-visemes" / "shot.usda"
W, H = 96, 72


def _frame_of(speech, symbol: str) -> int:
    for sym, start, end in speech.phones:
        if sym == symbol:
            return round(speech.start_frame + (start + end) / 2 * float(speech.fps))
    pytest.skip(f"the sample shot has no /{symbol}/")


@pytest.fixture(scope="module")
def sample():
    if not SHOT.is_file() or not (REPO / "sample_stages" / "head" / "head.usdc").is_file():
        pytest.skip("sample head or shot not built yet (diviseme samples sample_stages)")
    from diviseme.render.review import read_speech

    r = FrameRenderer(SHOT, Settings(W, H, 4), choose())
    speech = read_speech(str(SHOT), r.shot.fps)
    return r, speech


def _lips(r: FrameRenderer, frame: int) -> tuple[np.ndarray, float]:
    """Pixel position of the mouth and the lip aperture in mm, from the posed face."""
    from pxr import UsdGeom

    stage = r.shot.stage
    face = next(p for p in stage.Traverse()
                if p.IsA(UsdGeom.Mesh) and p.HasAttribute("diviseme:landmarks:names"))
    names = list(face.GetAttribute("diviseme:landmarks:names").Get())
    idx = list(face.GetAttribute("diviseme:landmarks:indices").Get())
    world = r.shot.poser.world_points(str(face.GetPath()), frame)
    pts = world @ r.shot.to_render[:3, :3] + r.shot.to_render[3, :3]
    upper, lower = pts[idx[names.index("upperLipCenter")]], pts[idx[names.index("lowerLipCenter")]]
    centre = project(r.shot.view, (upper + lower) / 2, W, H)[0]
    return centre, float(np.linalg.norm(upper - lower)) * 1000.0


def test_sample_shot_frames_are_named_after_the_shot_folder():
    assert shot_name(SHOT) == "all-visemes"


def test_mouth_opens_on_a_and_closes_on_m_in_the_rendered_frames(sample):
    r, speech = sample
    open_f, closed_f = _frame_of(speech, "A:"), _frame_of(speech, "m")
    (cx, cy), open_mm = _lips(r, open_f)
    _, closed_mm = _lips(r, closed_f)
    assert closed_mm < 1.5 and open_mm > 5 * closed_mm, (closed_mm, open_mm)
    a, _ = r.render(open_f)
    b, _ = r.render(closed_f)
    diff = np.abs(a["RGBA"][..., :3] - b["RGBA"][..., :3]).mean(axis=2)
    ys, xs = np.mgrid[0:H, 0:W]
    near = (np.abs(xs - cx) < W * 0.08) & (np.abs(ys - cy) < H * 0.08)
    far = (ys < cy - H * 0.25)  # the top of the head, well away from the mouth
    assert diff[near].mean() > 0.02
    assert diff[near].mean() > 4 * diff[far].mean()
