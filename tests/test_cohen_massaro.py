"""Cohen & Massaro's dominance model: the formula, rest in pauses, windowing, parameter files."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from diviseme.database import default_database
from diviseme.datafiles import bundled
from diviseme.errors import DatabaseError
from diviseme.generator import generate
from diviseme.methods import cohen_massaro
from diviseme.methods.cohen_massaro import Parameters, default_parameters, load_parameters
from diviseme.utterance import Utterance
from diviseme.visemes import default_viseme_table

AFFLUENCE = [("_", 0.10), ("{", 0.12), ("f", 0.09), ("l", 0.07), ("u:", 0.10),
             ("@", 0.06), ("n", 0.07), ("s", 0.10), ("_", 0.10)]


def _raw() -> dict:
    return copy.deepcopy(bundled("cohen_massaro.json", cohen_massaro.SCHEMA))


def _weights(items, times, params=None):
    return cohen_massaro.weights(Utterance.from_items(items), default_database(),
                                 default_viseme_table(), np.asarray(times, float), params)


def _au(name):
    return default_database().au_index(name)


def test_a_lone_vowel_blends_its_target_against_the_rest_dominance_exactly():
    params = default_parameters()
    v1 = params.classes["V1"].dominance_of("au09_jawOpenWide")
    pause = params.pause
    target = params.classes["V1"].targets["au09_jawOpenWide"]
    # /A:/ from 1.0 to 1.2 s between long pauses: centre 1.1 s, 0.1 s from either pause.
    items = [("_", 1.0), ("A:", 0.2), ("_", 1.0)]
    t = [1.1, 1.15, 1.05]
    w = _weights(items, t)[:, _au("au09_jawOpenWide")]
    rest_centre = pause.alpha * math.exp(-pause.theta_anticipatory * 0.1)
    assert w[0] == pytest.approx(v1.alpha * target / (v1.alpha + rest_centre), rel=1e-5)
    # 50 ms after the centre: the vowel's carry-over rate; the pause is 50 ms ahead.
    d_after = v1.alpha * math.exp(-v1.theta_carryover * 0.05)
    rest_after = pause.alpha * math.exp(-pause.theta_anticipatory * 0.05)
    assert w[1] == pytest.approx(d_after * target / (d_after + rest_after), rel=1e-5)
    # 50 ms before it: the anticipatory rate, against the pause that ended 50 ms ago.
    d_before = v1.alpha * math.exp(-v1.theta_anticipatory * 0.05)
    rest_before = pause.alpha * math.exp(-pause.theta_carryover * 0.05)
    assert w[2] == pytest.approx(d_before * target / (d_before + rest_before), rel=1e-5)


def test_when_anticipation_is_slower_than_carry_over_then_the_shape_arrives_early_and_leaves_fast():
    raw = _raw()
    raw["classes"]["V1"]["dominance_by_au"]["au09_jawOpenWide"].update(
        {"theta_anticipatory": 4.0, "theta_carryover": 40.0})
    params = Parameters.from_dict(raw)
    items = [("_", 0.5), ("s", 0.1), ("A:", 0.2), ("s", 0.1), ("_", 0.5)]
    w = _weights(items, [0.6 - 0.05, 0.7 + 0.15], params)[:, _au("au09_jawOpenWide")]
    # Same distance (0.15 s) from the vowel centre at 0.7 s, before and after it.
    assert w[0] > 2 * w[1]


def test_pauses_rest_exactly_and_the_first_frame_rests_even_without_a_leading_pause():
    tracks = generate(Utterance.from_items([("p", 0.1), ("A:", 0.2), ("_", 0.6), ("m", 0.1),
                                            ("i:", 0.2), ("_", 0.4)]),
                      method="cohen-massaro", fps=100)
    assert np.all(tracks.weights[0] == 0)
    inner = (tracks.times > 0.3 + 0.12) & (tracks.times < 0.9 - 0.12)
    assert inner.sum() > 30 and np.all(tracks.weights[inner] == 0)
    assert np.all(tracks.weights[-1] == 0)


def test_t_is_rounded_in_two_and_not_in_tea():
    rounded = _au("au07_roundedOpen")
    spread = _au("au10_spreadClose")
    t_mid = [0.14]
    tea = _weights([("_", 0.1), ("t", 0.08), ("i:", 0.2), ("_", 0.1)], t_mid)[0]
    two = _weights([("_", 0.1), ("t", 0.08), ("u:", 0.2), ("_", 0.1)], t_mid)[0]
    assert two[rounded] > 0.25 and tea[rounded] == pytest.approx(0.0, abs=1e-6)
    assert tea[spread] > 0.1 and two[spread] == pytest.approx(0.0, abs=1e-6)


def test_bilabials_nearly_close_the_lips_between_open_vowels():
    items = [("_", 0.2), ("A:", 0.15), ("p", 0.09), ("A:", 0.15), ("_", 0.2)]
    w = _weights(items, [0.395, 0.275])
    closure = _au("au02_lipsPressed")
    assert w[0, closure] > 0.8  # at the /p/ centre
    assert w[1, closure] < 0.1  # at the vowel centre the lips are open


def test_a_diphthong_passes_through_its_two_vowels():
    times = np.arange(0, 0.5, 0.005)
    w = _weights([("_", 0.1), ("aI", 0.3), ("_", 0.1)], times)
    open_peak = times[np.argmax(w[:, _au("au09_jawOpenWide")])]
    close_peak = times[np.argmax(w[:, _au("au11_midOpenRelaxed")])]
    assert open_peak < 0.25 < close_peak


def test_a_phoneme_override_replaces_its_groups_target():
    # w has its own, stronger rounding than u: (same group "Both").
    times = [0.2]
    w_w = _weights([("_", 0.1), ("w", 0.2), ("_", 0.1)], times)[0, _au("au07_roundedOpen")]
    w_u = _weights([("_", 0.1), ("u:", 0.2), ("_", 0.1)], times)[0, _au("au07_roundedOpen")]
    assert w_w > w_u


def test_windowing_and_chunking_do_not_change_the_weights(monkeypatch):
    rng = np.random.default_rng(7)
    symbols = [s for s in default_viseme_table().phonemes.symbols if s != "_"]
    items = [("_", 0.2)]
    for _ in range(120):
        items.append((symbols[rng.integers(len(symbols))], float(rng.uniform(0.03, 0.2))))
        if rng.random() < 0.1:
            items.append(("_", float(rng.uniform(0.05, 0.5))))
    times = np.arange(0, sum(d for _, d in items), 1 / 30)
    windowed = _weights(items, times)
    raw = _raw()
    raw["negligible"] = 1e-12  # practically unwindowed
    wide = _weights(items, times, Parameters.from_dict(raw))
    # Cutting each dominance at 0.001 of its alpha moves no weight by half a percent.
    assert np.abs(windowed - wide).max() < 5e-3
    monkeypatch.setattr(cohen_massaro, "CHUNK_PAIRS", 50)
    chunked = _weights(items, times)
    assert np.abs(windowed - chunked).max() < 1e-6
    assert windowed.dtype == np.float32 and windowed.min() >= 0 and windowed.max() <= 1


def test_a_copied_parameter_file_loads_and_gives_the_same_tracks(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(_raw()), encoding="utf-8")
    mine = load_parameters(path)
    u = Utterance.from_items(AFFLUENCE)
    a = generate(u, method="cohen-massaro", parameters=mine).weights
    b = generate(u, method="cohen-massaro").weights
    assert np.array_equal(a, b)


@pytest.mark.parametrize("edit,named", [
    (lambda r: r["classes"]["C1"]["dominance"].update(theta_anticipatory=-3), "classes.C1.dominance.theta_anticipatory"),
    (lambda r: r["classes"].pop("V2"), "no entry for group 'V2'"),
    (lambda r: r["classes"]["V1"]["targets"].update(au09_jawOpenWide=1.5), "classes.V1.targets.au09_jawOpenWide"),
    (lambda r: r["classes"]["C4"].update(dominence={}), "classes.C4: unknown keys ['dominence']"),
    (lambda r: r["phonemes"]["w"].update(like="V9"), "phonemes.w: 'like' must name a group"),
    (lambda r: r.update(negligible=0), "negligible"),
    (lambda r: r["pause"].update(ramp_s="long"), "pause.ramp_s"),
])
def test_when_a_parameter_is_bad_then_loading_names_the_entry(tmp_path, edit, named):
    raw = _raw()
    edit(raw)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(raw), encoding="utf-8")
    with pytest.raises(DatabaseError) as err:
        load_parameters(path)
    assert named in str(err.value) and str(path) in str(err.value)


def test_when_a_target_names_an_au_the_database_lacks_then_generation_says_which():
    raw = _raw()
    raw["classes"]["C6"]["targets"]["au99_tongueCurl"] = 0.5
    params = Parameters.from_dict(raw)
    with pytest.raises(DatabaseError, match=r"classes\.C6\.targets\.au99_tongueCurl"):
        generate(Utterance.from_items(AFFLUENCE), method="cohen-massaro", parameters=params)


def test_when_the_schema_is_not_cohen_massaro_then_loading_fails(tmp_path):
    raw = _raw()
    raw["schema"] = "diviseme.Database.1"
    path = tmp_path / "wrong.json"
    path.write_text(json.dumps(raw), encoding="utf-8")
    with pytest.raises(DatabaseError, match="CohenMassaroParameters"):
        load_parameters(path)


def test_the_bundled_parameters_cite_cohen_and_massaro_1993():
    raw = _raw()
    assert raw["schema"] == "diviseme.CohenMassaroParameters.1"
    assert any("Cohen" in r and "1993" in r and "coarticulation" in r for r in raw["references"])
