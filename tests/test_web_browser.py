"""The review page in Debian's Chromium (headless, driven by playwright-core): weights, pictures, sound."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from mouth_light import cheek_points, interior_to_cheek
from pxr import Gf, Usd, UsdGeom, UsdSkel
from web_shots import built_player, shot_with_sound

from diviseme.console import web
from diviseme.measure.skinning import SkelPoser
from diviseme.usd.schema import LANDMARKS_API
from diviseme.web.static_server import site_server

REPO = Path(__file__).resolve().parent.parent
CHROMIUM = os.environ.get("DIVISEME_CHROMIUM", "/usr/bin/chromium")
MOUTH = ("upperLipCenter", "lowerLipCenter", "mouthCornerLeft", "mouthCornerRight")


def browser_command() -> list[str]:
    """``node web/tools/drive.mjs``, or a skip saying what is missing."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed (make test installs it as root on Debian)")
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"Chromium not found at {CHROMIUM} (make test installs Debian's chromium as root)")
    if not (REPO / "web" / "node_modules" / "playwright-core").is_dir():
        pytest.skip("web/node_modules is missing: run make web (npm ci)")
    return [node, str(REPO / "web" / "tools" / "drive.mjs")]


class served:
    """A site folder on a free localhost port for the length of a with-block."""

    def __init__(self, folder: Path):
        self.server = site_server(folder)

    def __enter__(self) -> str:
        threading.Thread(target=self.server.serve_forever, daemon=True).start()
        return f"http://127.0.0.1:{self.server.server_address[1]}/"

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


def drive(url: str, plan: list[dict], folder: Path, microphone: Path | None = None) -> list:
    """Run ``plan`` in one Chromium session; the result of each step. ``microphone``: a WAV
    that Chromium's fake capture device plays as the microphone."""
    plan_file = folder / "plan.json"
    plan_file.write_text(json.dumps(plan))
    env = dict(os.environ, DIVISEME_FAKE_MICROPHONE=str(microphone)) if microphone else None
    done = subprocess.run(browser_command() + [url, str(plan_file)], capture_output=True,
                          text=True, timeout=120, cwd=REPO / "web", env=env)
    out = json.loads(done.stdout.strip().splitlines()[-1]) if done.stdout.strip() else {}
    assert done.returncode == 0 and "error" not in out, (out.get("error"), done.stderr[-2000:])
    return out["results"]


def _pick(data: dict, channel: str, phonemes: set[str]) -> int:
    k = data["channels"].index(channel)
    rows = [i for i, r in enumerate(data["frames"]) if r["phoneme"] in phonemes]
    return max(rows, key=lambda i: data["frames"][i]["weights"][k])


def _mouth_points(shot: Path, frame: int) -> np.ndarray:
    """The lips' landmarks posed by UsdSkel at ``frame``, in glTF metres."""
    stage = Usd.Stage.Open(str(shot))
    face = next(p for p in stage.Traverse() if p.HasAPI(LANDMARKS_API))
    names = list(face.GetAttribute("diviseme:landmarks:names").Get())
    indices = list(face.GetAttribute("diviseme:landmarks:indices").Get())
    points = SkelPoser(stage).world_points(str(face.GetPath()), frame)
    return points[[indices[names.index(n)] for n in MOUTH]] * UsdGeom.GetStageMetersPerUnit(stage)


def _stage_weights(shot: Path, frame: int) -> dict[str, dict[str, float]]:
    """Each head mesh's blendshape weights at ``frame``, as UsdSkel gives them."""
    stage = Usd.Stage.Open(str(shot))
    anim = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    order = [str(t) for t in UsdSkel.Animation(anim).GetBlendShapesAttr().Get()]
    weights = UsdSkel.Animation(anim).GetBlendShapeWeightsAttr().Get(frame)
    out = {}
    for prim in stage.Traverse():
        tokens = UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get() if prim.IsA(UsdGeom.Mesh) else None
        if tokens:
            out[prim.GetName()] = {t: float(weights[order.index(t)]) if t in order else 0.0 for t in tokens}
    return out


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    browser_command()
    built_player()
    from conftest import SHARED_DATA

    folder = tmp_path_factory.mktemp("browser")
    shared = SHARED_DATA if (SHARED_DATA / "SOURCES.md").is_file() else None
    (folder / "shot").mkdir()
    shot = shot_with_sound(folder / "shot", shared, "--no-motion")
    site = folder / "site"
    assert web.main([str(shot), "-o", str(site), "-q"]) == 0
    data = json.loads((site / "frames.json").read_text())
    closed = _pick(data, "au02_lipsPressed", {"p", "b", "m"})
    open_ = _pick(data, "au09_jawOpenWide", {"A:", "{", "Q", "V", "a", "aI", "aU", "O:"})
    start = data["start_frame"]
    seek_to = len(data["frames"]) // 3
    plan = [
        {"do": "seek", "frame": closed}, {"do": "influences"},
        {"do": "screenshot", "path": str(folder / "closed.png")},
        {"do": "seek", "frame": open_}, {"do": "influences"},
        {"do": "screenshot", "path": str(folder / "open.png")},
        *[{"do": "project", "point": [float(v) for v in p]}
          for f in (closed, open_) for p in _mouth_points(shot, start + f)],
        *[{"do": "project", "point": [float(v) for v in p]}
          for p in cheek_points(_mouth_points(shot, start + open_), np.array([0.0, 1.0, 0.0]))],
        {"do": "play"}, {"do": "wait", "ms": 300}, {"do": "seek", "frame": seek_to},
        {"do": "wait", "ms": 300}, {"do": "pause"},
    ]
    with served(site) as url:
        results = drive(url, plan, folder)
    return {"shot": shot, "data": data, "closed": closed, "open": open_, "seek_to": seek_to,
            "results": results, "folder": folder}


def test_when_the_page_seeks_to_a_bilabial_and_an_open_vowel_then_its_morph_targets_are_the_stages(session):
    data, results = session["data"], session["results"]
    for frame, shown, influences in ((session["closed"], results[0], results[1]),
                                     (session["open"], results[3], results[4])):
        row = data["frames"][frame]
        assert shown["frame"] == frame and shown["shown"] == str(row["frame"])
        assert shown["phoneme"] == row["phoneme"]
        expected = _stage_weights(session["shot"], row["frame"])
        assert set(influences) == set(expected)
        for mesh, weights in expected.items():
            for token, value in weights.items():
                assert abs(influences[mesh][token] - value) < 1e-4, (mesh, token, row["frame"])
    closed = results[1]["Face"]["au02_lipsPressed"]
    opened = results[4]["Face"]["au09_jawOpenWide"]
    assert closed > 0.5 and opened > 0.3  # the frames show what they were picked for


def _image(path) -> np.ndarray:
    pixels = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)
    return np.asarray(pixels, dtype=np.float64)[..., :3] * 255.0


def test_when_the_mouth_closes_and_opens_then_the_pictures_differ_at_the_mouth_and_little_elsewhere(session):
    results = session["results"]
    closed, opened = _image(session["folder"] / "closed.png"), _image(session["folder"] / "open.png")
    assert closed.shape == opened.shape and closed.shape[0] > 200
    changed = np.abs(closed - opened).max(axis=2) > 12
    mouth = np.array([r for r in results[6:14]])  # the lips' landmarks at both frames, in pixels
    width = np.ptp(mouth[:, 0])
    # the lips and the jaw below them: an open jaw moves the chin and the jaw line
    x0, x1 = mouth[:, 0].min() - 0.8 * width, mouth[:, 0].max() + 0.8 * width
    y0, y1 = mouth[:, 1].min() - 0.5 * width, mouth[:, 1].max() + 1.2 * width
    inside = np.zeros_like(changed)
    inside[int(max(y0, 0)):int(y1), int(max(x0, 0)):int(x1)] = True
    assert width > 20
    assert changed[inside].mean() > 0.10
    assert changed[~inside].mean() < 0.01
    assert changed[inside].mean() > 20 * changed[~inside].mean()


def test_when_the_mouth_is_open_then_the_page_shows_its_inside_far_darker_than_the_cheek(session):
    """The glTF's vertex colours (the head's primvars:diviseme:cavity) darken the mouth's
    inside: without them the page lit the tongue and teeth nearly as brightly as the cheek
    (0.93 of its luminance at all-visemes' widest frame; 0.11 with them)."""
    results = session["results"]
    srgb = _image(session["folder"] / "open.png") / 255.0
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    lips = np.array(results[10:14])  # the open frame's lip landmarks, in pixels
    cheeks = np.array(results[14:16])
    ratio, inside, cheek = interior_to_cheek(linear, lips, cheeks)
    assert cheek > 0.2  # the cheek is lit skin, not the background
    assert ratio < 0.3, (ratio, inside, cheek)


def test_when_the_page_is_seeked_while_playing_then_the_sound_and_the_frame_agree(session):
    results, data = session["results"], session["data"]
    fps = data["fps"]["value"]
    played, sought, paused = results[17], results[18], results[-1]
    assert played["audioTime"] > 0.1  # the sound ran before the seek
    at_seek = sought["atSeek"]
    assert at_seek["frame"] == session["seek_to"]
    assert abs(at_seek["audioTime"] - (session["seek_to"] + 0.5) / fps) < 0.5 / fps
    # the first frame drawn while playing on is the sound's frame at that moment
    drawn = sought["lastShown"]
    assert drawn["audioTime"] >= at_seek["audioTime"] - 1e-6
    assert drawn["frame"] == int(drawn["audioTime"] * fps + 1e-6)
    assert paused["audioTime"] > sought["audioTime"]  # it played on from the frame sought
    assert abs(paused["frame"] - int(paused["audioTime"] * fps)) <= 1
    assert paused["shown"] == str(data["frames"][paused["frame"]]["frame"])


@pytest.fixture()
def stream_server():
    """A real `diviseme serve` on a free port; its ws:// URL."""
    import importlib.util
    import re
    import sys

    if importlib.util.find_spec("diviseme.console.serve") is None:
        pytest.skip("diviseme serve is not in this build")
    process = subprocess.Popen([sys.executable, "-m", "diviseme", "serve", "--port", "0", "--seed", "3"],
                               stderr=subprocess.PIPE, text=True)
    try:
        line = process.stderr.readline()
        found = re.search(r"ws://[\d.]+:(\d+)", line)
        assert found, line
        yield f"ws://127.0.0.1:{found.group(1)}"
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_when_live_mode_connects_to_diviseme_serve_then_the_page_poses_the_head_from_its_frames(
        session, stream_server, tmp_path):
    browser_command()
    plan = [{"do": "live", "url": stream_server, "text": "Bob bought a big apple, and Mary made a map.",
             "timeout": 30000}]
    with served(session["folder"] / "site") as url:
        live = drive(url, plan, tmp_path)[0]
    counts, log = live["counts"], live["log"]
    assert live["mode"] == "live" and counts["ended"] == 1
    assert live["status"] == f"utterance done: {counts['received']} frames" and counts["received"] > 40
    # software WebGL draws a few pictures a second: each one shows the frame the sound is at
    assert counts["shown"] == len(log) >= 3
    assert [e["frame"] for e in log] == sorted({e["frame"] for e in log})
    assert max(e["error"] for e in log) < 1e-6  # the head's influences are the frame's weights
    assert max(e["peak"] for e in log) > 0.2
    assert live["shown"] == str(live["lastLive"]["frame"])
    # the living head's joints: the bone is the skeleton's rest rotation times the streamed one
    rest = _rest_rotations(session["shot"])
    joints = live["lastLive"]["joints"]
    assert joints
    for name, q in joints.items():
        key = name.split("/")[-1]
        x, y, z, w = rest[key]
        expected = Gf.Quatd(w, x, y, z) * Gf.Quatd(q[3], q[0], q[1], q[2])
        want = [*expected.GetImaginary(), expected.GetReal()]
        got = live["bones"][key]
        assert min(np.abs(np.subtract(got, want)).max(), np.abs(np.add(got, want)).max()) < 1e-5, key
    assert any(abs(q[3]) < 0.99999 for q in joints.values())  # the head moved


def test_when_the_page_listens_to_the_microphone_then_the_head_moves_from_the_returned_weights(
        session, stream_server, tmp_path, shared_data):
    browser_command()
    take = shared_data / "audio" / "arctic_a0009.wav"
    plan = [{"do": "microphone", "url": stream_server, "frames": 30, "timeout": 40000}]
    with served(session["folder"] / "site") as url:
        live = drive(url, plan, tmp_path, microphone=take)[0]
    counts, log = live["counts"], live["log"]
    assert live["mode"] == "live" and live["status"] == "listening to the microphone"
    assert counts["received"] >= 30 and counts["shown"] == len(log) >= 3
    assert max(e["error"] for e in log) < 1e-6  # the head's influences are the frame's weights
    # speech came through: some shown frame is of a phone and opens or shapes the mouth
    assert any(e["peak"] > 0.2 for e in log), [e["peak"] for e in log]
    # the page asks for provisional frames: the head shows them where no final frame is yet,
    # follows the newest frame (never back in time), and a final frame replaces only the
    # provisional one of its own time
    assert counts["provisional"] > 0 and any(e["provisional"] for e in log)
    for before, after in zip(log, log[1:]):
        assert after["frame"] > before["frame"] or (
            after["frame"] == before["frame"] and before["provisional"] and not after["provisional"])


def _rest_rotations(shot: Path) -> dict[str, list[float]]:
    """Each joint's rest rotation (x, y, z, w) from the head's Skeleton, by its last name."""
    stage = Usd.Stage.Open(str(shot))
    skel = UsdSkel.Skeleton(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)))
    _, rotations, _ = UsdSkel.DecomposeTransforms(skel.GetRestTransformsAttr().Get())
    return {str(n).split("/")[-1]: [*r.GetImaginary(), r.GetReal()]
            for n, r in zip(skel.GetJointsAttr().Get(), rotations)}


def test_when_the_shot_is_of_an_arkit_named_head_then_live_mode_poses_it_through_the_shots_mapping(
        stream_server, tmp_path):
    """ICT-FaceKit as Blender exports it names its shapes as ARKit does (jawOpen, jawOpen2 on
    the teeth): the page applies the gains the shot was made with to the streamed AU weights."""
    from conftest import SHARED_DATA

    from diviseme.console import say
    from diviseme.database import default_database
    from diviseme.usd.binding import bind_head
    from diviseme.usd.mapping import mappable_names

    browser_command()
    built_player()
    ict = SHARED_DATA / "heads" / "ict-facekit" / "ict-arkit-parts.usdc"
    if not ict.is_file():
        pytest.skip(f"the ICT-FaceKit head is not at {ict}")
    shot = tmp_path / "shot" / "shot.usda"
    assert say.main(["Bob bought a big apple.", "--head", str(ict), "--mapping", "arkit",
                     "-o", str(shot), "-q"]) == 0
    site = tmp_path / "site"
    assert web.main([str(shot), "-o", str(site), "-q"]) == 0
    live_map = json.loads((site / "frames.json").read_text())["live"]
    assert live_map["source"] == "mapping arkit" and "jawOpen" in live_map["targets"]
    assert live_map["joints"] == {"root/neck": "neck", "root/neck/head": "head"}
    plan = [{"do": "live", "url": stream_server, "text": "Bob bought a big apple, and Mary made a map.",
             "timeout": 30000}]
    with served(site) as url:
        live = drive(url, plan, tmp_path)[0]
    log = live["log"]
    assert live["counts"]["ended"] == 1 and len(log) >= 3
    # the shapes the page set are what the shot's writer makes of the same AU weights
    _, shape_map = bind_head(str(shot), mappable_names(list(default_database().au_names)), [],
                             "arkit")
    for entry in log:
        aus = np.array([[entry["weights"].get(au, 0.0) for au in shape_map.au_names]])
        expected = shape_map.apply(aus)[0]
        got = np.array([entry["shapes"].get(s, 0.0) for s in shape_map.shape_names])
        assert np.abs(got - expected).max() < 2e-6, entry["frame"]
        assert entry["error"] < 1e-6  # and the morph targets hold them
    assert max(e["posed"] for e in log) > 0.2  # the ARKit-named head moved
    # the streamed neck and head rotations land on ICT's bones of those names: the bone's
    # rest rotation times the motion carried from the Z-up stage into glTF's Y-up space
    skeleton = json.loads((site / "frames.json").read_text())["skeleton"]
    ax, ay, az, aw = skeleton["axis"]
    axis = Gf.Quatd(aw, ax, ay, az)
    assert abs(aw) < 0.99  # ICT as Blender exports it is Z-up: the axis is not the identity
    joints = live["lastLive"]["joints"]
    assert set(joints) == {"root/neck", "root/neck/head"}
    for name, q in joints.items():
        key = live_map["joints"][name]
        x, y, z, w = skeleton["rest_rotations"][key]
        motion = axis * Gf.Quatd(q[3], q[0], q[1], q[2]) * axis.GetInverse()
        expected = Gf.Quatd(w, x, y, z) * motion
        want = [*expected.GetImaginary(), expected.GetReal()]
        got = live["bones"][key]
        assert min(np.abs(np.subtract(got, want)).max(), np.abs(np.add(got, want)).max()) < 1e-5, key
