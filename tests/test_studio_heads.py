"""Heads as studios hand them over (tests/studio_heads.py): checked, landmarked, calibrated, spoken.

Each case is built from ICT-FaceKit once per session: lips sealed or overlapping 1 mm at
rest, Oculus visemes only, five vowels only, no jawOpen, metres and Z up. None needs a
hand-written file: head check chooses the mapping, head landmarks finds the lips, head
calibrate fits the bundled mapping, and the calibrated head meets the articulation table.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
import studio_heads
from ict_heads import HAND_LANDMARKS, marked_head
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

from diviseme.console import main as cli
from diviseme.database import default_database
from diviseme.measure.mouth import measure_stage
from diviseme.usd.binding import binding_for, find_heads, used_action_units
from diviseme.usd.mapping import load_mapping, mappable_names
from diviseme.usd.mapping_names import choose_mapping, resolve_names
from diviseme.usd.schema import read_landmarks

DB = default_database()
CASES = ("sealed", "overlapping", "oculus", "aiueo", "no_jaw_open", "metres_z_up")
MAPPING = {"oculus": "oculus", "aiueo": "vowels"}  # the others: arkit
FACE = studio_heads.FACE


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli(argv)
    return code, out.getvalue(), err.getvalue()


class _Studio:
    """The built heads, their landmark layers and calibrations, each made once."""

    def __init__(self, root, source):
        self.root, self.source = root, source
        self.heads = studio_heads.build_all(root / "heads", source)
        self._layers, self._calibrated = {}, {}

    def layer(self, name: str):
        if name not in self._layers:
            out = self.root / "landmarks" / f"{name}.usda"
            code, stdout, stderr = _run(["head", "landmarks", str(self.heads[name]), "-o",
                                         str(out)])
            assert code == 0, stderr
            self._layers[name] = (out, stdout, stderr)
        return self._layers[name]

    def calibrated(self, name: str):
        if name not in self._calibrated:
            out = self.root / "mappings" / f"{name}.json"
            # no --mapping: calibrate takes the one head check chooses
            code, stdout, stderr = _run(["head", "calibrate", str(self.layer(name)[0]),
                                         "-o", str(out), "--json", "-q"])
            assert code == 0, stderr
            summary = json.loads(stdout)
            assert summary["mapping"] == MAPPING.get(name, "arkit")
            self._calibrated[name] = (out, summary)
        return self._calibrated[name]


@pytest.fixture(scope="session")
def studio(shared_data, tmp_path_factory):
    source = shared_data / "heads" / "ict-facekit" / "ict-arkit-parts.usdc"
    if not source.is_file():
        pytest.skip(f"ICT-FaceKit head not found at {source}")
    return _Studio(tmp_path_factory.mktemp("studio"), source)


def _points(path, mesh=FACE):
    stage = Usd.Stage.Open(str(path))
    return stage, np.array(UsdGeom.Mesh(stage.GetPrimAtPath(mesh)).GetPointsAttr().Get(),
                           dtype=np.float64)


def _tokens(path, mesh=FACE):
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(mesh)
    return [str(t) for t in UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get()]


def test_when_the_studio_heads_are_built_then_each_has_its_quirk(studio):
    up = np.array([0.0, 0.0, 1.0])  # the file's own axes under /root: Z up, metres
    _, sealed = _points(studio.heads["sealed"])
    _, overlapping = _points(studio.heads["overlapping"])
    u, lo = studio_heads.UPPER_LIP, studio_heads.LOWER_LIP
    assert (sealed[u] - sealed[lo]) @ up * 1000 == pytest.approx(0.0, abs=1e-3)
    assert (overlapping[u] - overlapping[lo]) @ up * 1000 == pytest.approx(-1.0, abs=1e-3)
    assert _tokens(studio.heads["oculus"]) == list(studio_heads.OCULUS)
    assert _tokens(studio.heads["aiueo"]) == ["A", "I", "U", "E", "O"]
    no_jaw = _tokens(studio.heads["no_jaw_open"])
    assert "jawOpen" not in no_jaw and "viseme_aa" in no_jaw and "mouthFunnel" in no_jaw
    stage = Usd.Stage.Open(str(studio.heads["metres_z_up"]))
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0


@pytest.mark.parametrize("name", CASES)
def test_when_landmarks_are_found_on_a_studio_head_then_the_lips_are_the_inner_centres(
        studio, name):
    layer, _, stderr = studio.layer(name)
    stage = Usd.Stage.Open(str(layer))
    marks = read_landmarks(stage.GetPrimAtPath(FACE))
    assert marks["upperLipCenter"] == HAND_LANDMARKS["upperLipCenter"]
    assert marks["lowerLipCenter"] == HAND_LANDMARKS["lowerLipCenter"]
    to_mm = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
    from diviseme.heads.calibrate import pose_points

    rest = pose_points(stage, stage.GetPrimAtPath(FACE), [{}])[0]
    for corner in ("mouthCornerLeft", "mouthCornerRight"):
        off = np.linalg.norm(rest[marks[corner]] - rest[HAND_LANDMARKS[corner]]) * to_mm
        assert off <= 2.0, f"{corner} {off:.2f} mm from the hand-picked corner"
    assert "unsure" not in stderr
    if name in MAPPING:  # chosen as head check chooses, said in one line
        assert f"mapping {MAPPING[name]}:" in stderr


@pytest.mark.parametrize("name, closed, rest", [
    ("overlapping", -1.04, 0.0), ("sealed", 0.0, 0.28), ("metres_z_up", 0.0, 0.81)])
def test_when_a_head_rests_with_its_lips_touching_then_the_aperture_counts_from_there(
        studio, name, closed, rest):
    m = measure_stage(studio.layer(name)[0])
    assert m.closed_mm == pytest.approx(closed, abs=0.02)
    assert m.rest["aperture_mm"] == pytest.approx(rest, abs=0.02)
    assert m.frames[0].aperture_mm == pytest.approx(rest, abs=0.02)
    assert ("overlap by 1.04 mm" in m.closure) == (name == "overlapping")


@pytest.mark.parametrize("name, chosen, why", [
    ("oculus", "oculus", "the head has all 15 of its shapes"),
    ("aiueo", "vowels", "the head has all 5 of its shapes (U, I, A, E, O)"),
    ("no_jaw_open", "arkit", "jawOpen is driven through viseme_aa (the head has no jawOpen)"),
    ("sealed", "arkit", "the head has all 27 of its shapes"),
])
def test_when_head_check_runs_without_a_mapping_then_it_says_which_it_chose_and_why(
        studio, name, chosen, why):
    code, out, _ = _run(["head", "check", str(studio.heads[name])])
    assert code == 0
    line = next(ln for ln in out.splitlines() if ln.startswith("diviseme head check: mapping"))
    assert line.startswith(f"diviseme head check: mapping {chosen}: ") and why in line
    assert line.endswith("(--mapping picks another)")


def test_when_head_check_is_given_a_mapping_then_it_uses_that_one(studio):
    code, out, _ = _run(["head", "check", str(studio.heads["oculus"]), "--mapping", "arkit",
                         "--json"])
    report = json.loads(out)
    assert code == 1 and report["chosen"] == "mapping arkit: given by --mapping"
    unbound = [f for f in report["findings"] if f["code"] == "ActionUnitsUnbound"]
    assert unbound and "names 26 blendshape(s)" in unbound[0]["message"]
    assert "mouthPucker" in unbound[0]["message"]


@pytest.mark.parametrize("names", [
    {"A": "Fcl_MTH_A", "I": "Fcl_MTH_I", "U": "Fcl_MTH_U", "E": "Fcl_MTH_E", "O": "Fcl_MTH_O"},
    {"A": "\u3042", "I": "\u3044", "U": "\u3046", "E": "\u3048", "O": "\u304a"},
    {"A": "vrc.v_aa", "I": "vrc.v_ih", "U": "vrc.v_ou", "E": "vrc.v_e", "O": "vrc.v_oh"},
    {"A": "mouth_a", "I": "MOUTH_I", "U": "Mouth_U", "E": "mouth_e", "O": "mouth_o"},
])
def test_when_the_vowels_are_named_as_avatar_formats_name_them_then_the_vowel_mapping_fits(
        studio, tmp_path, names):
    head = studio_heads.aiueo(tmp_path / "vowels.usdc", studio.source, names=names)
    stage = Usd.Stage.Open(str(head))
    binding = binding_for(stage, find_heads(stage, str(head))[0], str(head))
    choice = choose_mapping(binding, mappable_names(DB.au_names), used_action_units(DB))
    assert choice.name == "vowels"
    resolved = resolve_names(load_mapping("vowels", DB.au_names), binding)
    assert resolved.missing == []
    assert dict(resolved.mapping.targets["au09_jawOpenWide"]) == {names["A"]: 0.9}


def test_when_set_is_given_then_the_landmark_goes_on_that_point(studio, tmp_path):
    out = tmp_path / "set.usda"
    code, stdout, _ = _run(["head", "landmarks", str(studio.heads["overlapping"]), "-o",
                            str(out), "--set", "lowerLipCenter=5519", "-q"])
    assert code == 0
    stage = Usd.Stage.Open(str(out))
    assert read_landmarks(stage.GetPrimAtPath(FACE))["lowerLipCenter"] == 5519
    assert "point   5519" in stdout and "set by hand (--set)" in stdout


@pytest.mark.parametrize("item, says", [
    ("lipCenter=5", "expected NAME=INDEX"),
    ("lowerLipCenter=x", "expected NAME=INDEX"),
    ("lowerLipCenter=999999", f"the mesh <{FACE}> has 14062 points"),
])
def test_when_set_is_malformed_then_one_line_says_what_is_valid_and_nothing_is_written(
        studio, tmp_path, item, says):
    out = tmp_path / "bad.usda"
    code, _, stderr = _run(["head", "landmarks", str(studio.heads["sealed"]), "-o", str(out),
                            "--set", item, "-q"])
    assert code != 0 and says in stderr and stderr.count("\n") == 1
    assert stderr.startswith("diviseme head landmarks: error: ")
    assert not out.exists()


def test_when_the_landmarks_are_refused_then_the_picture_of_the_candidates_is_written(
        studio, tmp_path):
    out, picture = tmp_path / "refused.usda", tmp_path / "refused.png"
    code, _, stderr = _run(["head", "landmarks", str(studio.heads["sealed"]), "-o", str(out),
                            "--set", f"upperLipCenter={HAND_LANDMARKS['chin']}"])
    assert code != 0 and "not on a mouth" in stderr and "--set NAME=INDEX" in stderr
    assert not out.exists()
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_when_two_lower_lip_points_lie_as_near_the_upper_then_the_pick_is_said_unsure(
        studio, tmp_path):
    # a second lower-lip point moved to the lower lip centre's distance from the upper one
    stage, points = _points(studio.heads["overlapping"])
    u, lo, other = studio_heads.UPPER_LIP, studio_heads.LOWER_LIP, 5519
    reach = np.linalg.norm(points[lo] - points[u])
    towards = (points[other] - points[u]) / np.linalg.norm(points[other] - points[u])
    points[other] = points[u] + towards * (reach + 0.00003)
    layer = Sdf.Layer.CreateNew(str(tmp_path / "unsure.usda"))
    layer.subLayerPaths.append(str(studio.heads["overlapping"]))
    for key in ("upAxis", "metersPerUnit", "defaultPrim"):
        layer.pseudoRoot.SetInfo(key, stage.GetRootLayer().pseudoRoot.GetInfo(key))
    over = Usd.Stage.Open(layer)
    over.GetPrimAtPath(FACE).GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(
        points.astype(np.float32)))
    layer.Save()
    code, _, stderr = _run(["head", "landmarks", layer.identifier, "-o",
                            str(tmp_path / "lm.usda")])
    assert code == 0
    line = next(ln for ln in stderr.splitlines() if "unsure" in ln)
    assert line.startswith("diviseme head landmarks: unsure of lowerLipCenter: points ")
    assert "5519" in line and "--set lowerLipCenter=INDEX" in line
    assert (tmp_path / "lm.png").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("name", CASES)
def test_when_a_studio_head_is_calibrated_then_it_meets_the_table(studio, name):
    path, report = studio.calibrated(name)
    rows = {(r["class"], r["quantity"]): r["after"] for r in report["classes"]}
    closed = rows[("bilabial", "aperture_mm")]
    assert closed["ok"] == closed["n"] == 42 and closed["max"] <= 1.0
    opened = rows[("open", "aperture_mm")]
    assert opened["ok"] == opened["n"] and opened["min"] >= 8.0
    contact = rows[("labiodental", "lip_teeth_mm")]
    if name == "aiueo":  # no vowel brings the lower lip to the teeth
        assert contact["ok"] == 0 and contact["min"] > 2.0
    else:
        assert contact["ok"] == contact["n"] and contact["max"] <= 2.0
    doc = json.loads(path.read_text())
    wide = doc["action_units"]["au09_jawOpenWide"]["shapes"]
    if name == "no_jaw_open":  # the fallback is written under the head's own name
        assert "viseme_aa" in wide and "jawOpen" not in wide and "fallbacks" not in doc
    load_mapping(path, DB.au_names)


@pytest.mark.slow
@pytest.mark.parametrize("name", CASES)
def test_when_a_calibrated_studio_head_speaks_then_the_shot_meets_the_table(
        studio, tmp_path, name):
    mapping, _ = studio.calibrated(name)
    shot = tmp_path / f"{name}.usda"
    code, _, stderr = _run(["say", "Bob found five apples on the map.", "--head",
                            str(studio.layer(name)[0]), "--mapping", str(mapping), "-o",
                            str(shot), "-q"])
    assert code == 0, stderr
    code, out, _ = _run(["measure", str(shot), "--check", "--json"])
    judged = json.loads(out)["check"]["judgements"]
    by_class: dict[str, list] = {}
    for j in judged:
        by_class.setdefault(j["class"], []).append(j)
    assert {"bilabial", "open", "labiodental"} <= set(by_class)
    assert all(j["ok"] and j["value"] <= 1.0 for j in by_class["bilabial"])
    assert all(j["ok"] and j["value"] >= 8.0 for j in by_class["open"]
               if j["rule"] == "range")
    contact = [j for j in by_class["labiodental"] if j["quantity"] == "lip_teeth_mm"]
    assert all(j["ok"] for j in contact) == (name != "aiueo")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["overlapping", "oculus", "metres_z_up"])
def test_when_a_studio_head_shot_is_rendered_then_a_review_frame_is_written(
        studio, tmp_path, name):
    import OpenEXR

    mapping, _ = studio.calibrated(name)
    shot = tmp_path / f"{name}.usda"
    assert _run(["say", "Map.", "--head", str(studio.layer(name)[0]), "--mapping",
                 str(mapping), "-o", str(shot), "-q"])[0] == 0
    code, _, stderr = _run(["render", str(shot), "-o", str(tmp_path / "frames"), "--frames",
                            "1003", "--quality", "review", "-q"])
    assert code == 0, stderr
    with OpenEXR.File(str(tmp_path / "frames" / f"{name}.1003.exr")) as f:
        rgb = np.asarray(next(iter(f.channels().values())).pixels, dtype=np.float64)
    assert np.isfinite(rgb).all() and rgb.max() > 0.05


@pytest.mark.slow
def test_when_a_fit_leaves_the_bounds_then_calibrate_names_the_row_and_writes_nothing(
        studio, tmp_path):
    # "corners" put on the upper and the lower lip 2 mm apart: every opening of the jaw
    # "widens" that mouth several times over, which no gains in [0, 1] can bring back
    marks = dict(HAND_LANDMARKS, mouthCornerLeft=5526, mouthCornerRight=5515)
    head = marked_head(studio.heads["sealed"], tmp_path / "corners.usda", landmarks=marks,
                       incisor=True)
    out = tmp_path / "calibrated.json"
    code, _, stderr = _run(["head", "calibrate", str(head), "--mapping", "arkit", "-o",
                            str(out), "-q"])
    assert code != 0 and not out.exists()
    assert stderr.count("\n") == 1 and stderr.startswith("diviseme head calibrate: error: ")
    assert "the fit puts au01_roundedTeethClose at width_ratio 3.4" in stderr
    assert "outside the bounds 0.5..1.6 of data/calibration.json fit_bounds" in stderr
    assert "nothing written" in stderr


def test_when_the_fit_bounds_are_read_then_they_cover_every_judged_quantity():
    from diviseme.articulation import QUANTITIES
    from diviseme.datafiles import bundled

    bounds = bundled("calibration.json", "diviseme.Calibration")["fit_bounds"]
    assert set(bounds) == set(QUANTITIES)
    assert all(low < high for low, high in bounds.values())
    assert bounds["width_ratio"][0] > 0.02  # the absurd rounding of the report is out


def test_when_a_head_binds_by_its_own_au_names_then_calibrate_asks_for_a_mapping(tmp_path):
    from usd_test_heads import au_head

    head = au_head(tmp_path / "own-names.usda")
    out = tmp_path / "calibrated.json"
    code, stdout, stderr = _run(["head", "calibrate", str(head), "-o", str(out)])
    assert code == 1
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr
    assert "own-names.usda" in lines[0]
    assert "binds its AUs by their own names" in lines[0] and "give --mapping" in lines[0]
    assert not out.exists()
