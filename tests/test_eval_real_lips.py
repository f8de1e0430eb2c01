"""The real-lips evaluation (eval/real_lips.py): EMA reading, lagged r, skip reasons, one real run."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "eval"))

import ema_data  # noqa: E402
import lip_curves  # noqa: E402
import real_lips  # noqa: E402

FSEW = "mocha-timit/fsew0_001"
#: r of the loudness envelope (25 ms centred RMS in dBFS) with the sensor distance over
#: fsew0_001's speech: measured 0.541; 0.02 allows for another resampler's rounding
LOUDNESS_R = 0.541


def _spec() -> dict:
    return ema_data.load_corpora()["mocha-timit"]


# --- the EMA reader -------------------------------------------------------------------------

def test_the_loader_reads_fsew0_001_at_500_hz_with_lips_15_to_35_mm_apart(shared_data):
    rec = ema_data.read_recording(shared_data / "ema" / f"{FSEW}.ema", "mocha-timit", _spec())
    assert len(rec.times) == 966
    assert np.allclose(np.diff(rec.times), 0.002)
    assert 15.0 < rec.lip_mm.min() < 17.0  # the README: closed lips read about 16 mm
    assert rec.lip_mm.max() < 35.0
    assert rec.speech == (0.35, 1.67)
    assert rec.transcript == "This was easy for us."
    spoken = [p.symbol for p in rec.phones if p.symbol != ema_data.PAUSE]
    assert spoken == ["D", "I", "s", "w", "@", "z", "i:", "z", "i:", "f", "@", "r", "V", "s"]


def test_the_shared_folder_holds_fsew0_001_and_nothing_is_skipped(shared_data):
    found, skipped = ema_data.find_recordings(shared_data / "ema")
    assert [r.key for r in found] == [FSEW]
    assert skipped == []


# --- curves ---------------------------------------------------------------------------------

def _smooth_noise(n: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.convolve(rng.normal(size=n + 20), np.hanning(9), mode="valid")[:n]


@pytest.mark.parametrize("shift", [3, -2, 0])
def test_a_shifted_copy_gives_its_lag_back_with_r_1(shift):
    reference = _smooth_noise(200)
    ours = np.roll(reference, shift)  # ours[k] = reference[k - shift]: ours is late by shift
    rs = lip_curves.lagged_r(ours, reference, 40, 160, 10)
    lag, r = lip_curves.best_lag(rs)
    assert lag == shift
    assert r == pytest.approx(1.0, abs=1e-12)
    assert sorted(rs) == list(range(-10, 11))
    if shift:
        assert rs[0] < 0.99


def test_lags_that_reach_past_our_curve_are_left_out():
    reference = _smooth_noise(50)
    rs = lip_curves.lagged_r(reference, reference, 2, 45, 10)
    assert min(rs) == -2 and max(rs) == 4


def test_a_flat_curve_has_no_correlation():
    assert np.isnan(lip_curves.pearson(np.ones(10), np.arange(10.0)))


def test_a_held_minimum_is_timed_at_its_middle():
    grid = np.arange(40) / 100
    values = np.full(40, 8.0)
    values[10:15] = 0.5  # a closure held 50 ms
    values[12] = 0.45
    assert lip_curves.minimum_time(values, grid, 0.05, 0.3) == pytest.approx(0.12)
    assert lip_curves.minimum_time(values, grid, 0.5, 0.6) is None


def test_the_sensor_average_over_a_frame_keeps_a_ramp():
    times = np.arange(0, 1.0, 0.002)
    grid = lip_curves.frame_grid(0.9, 100)
    resampled = lip_curves.resample(times, 20.0 + 5.0 * times, grid, 100)
    inner = slice(1, -1)
    assert np.allclose(resampled[inner], 20.0 + 5.0 * grid[inner], atol=1e-9)


def test_the_loudness_of_a_tone_is_its_rms_in_dbfs_and_silence_the_floor():
    rate = 16000
    t = np.arange(rate) / rate
    x = np.where((t > 0.3) & (t < 0.7), 0.5 * np.sin(2 * np.pi * 200 * t), 0.0)
    db = lip_curves.loudness_db(x, rate, lip_curves.frame_grid(1.0, 100))
    assert db[50] == pytest.approx(20 * np.log10(0.5 / np.sqrt(2)), abs=0.1)
    assert db[10] == lip_curves.LOUDNESS_FLOOR_DB


# --- bad input ------------------------------------------------------------------------------

def _row(columns: int, time: float) -> str:
    return "\t".join([f"{time:.6f}", "1"] + ["100.0"] * (columns - 2))


def _recording(folder: Path, stem: str = "fsew0_001", *, lab=True, wav=True, columns=22,
               step=0.002, labels="0 0.1 sil\n0.1 0.3 m\n0.3 0.4 sil\n") -> Path:
    from diviseme.speech.audio import write_wav

    folder.mkdir(parents=True, exist_ok=True)
    ema = folder / f"{stem}.ema"
    ema.write_text("\n".join(_row(columns, i * step) for i in range(250)) + "\n")
    if lab:
        (folder / f"{stem}.lab").write_text(labels)
    if wav:
        write_wav(folder / f"{stem}.wav", np.zeros(8000, dtype=np.float32), 16000, bits=16)
    return ema


def _why(root: Path) -> list[str]:
    found, skipped = ema_data.find_recordings(root)
    assert found == []
    return [s["why"] for s in skipped]


def test_a_recording_without_labels_is_skipped_with_the_reason(tmp_path):
    _recording(tmp_path / "mocha-timit", lab=False)
    assert _why(tmp_path) == ["no phone labels (fsew0_001.lab beside it)"]


def test_a_recording_without_audio_is_skipped_with_the_reason(tmp_path):
    _recording(tmp_path / "mocha-timit", wav=False)
    assert _why(tmp_path) == ["no audio (fsew0_001.wav beside it)"]


def test_a_column_count_the_readme_does_not_describe_is_skipped_with_its_line(tmp_path):
    _recording(tmp_path / "mocha-timit", columns=21)
    assert _why(tmp_path) == ["fsew0_001.ema:1: 21 columns; its README describes 22 "
                              "(time, flag, coil coordinates)"]


def test_another_sample_rate_is_skipped(tmp_path):
    _recording(tmp_path / "mocha-timit", step=0.004)
    assert _why(tmp_path) == ["fsew0_001.ema: samples 4 ms apart; its README describes "
                              "500 Hz (2 ms)"]


def test_an_unknown_corpus_a_missing_transcript_and_an_unknown_label_are_skipped(tmp_path):
    _recording(tmp_path / "other-corpus")
    _recording(tmp_path / "mocha-timit", stem="fsew0_999")
    _recording(tmp_path / "mocha-timit", labels="0 0.1 sil\n0.1 0.3 qq\n")
    found, skipped = ema_data.find_recordings(tmp_path)
    assert found == []
    assert skipped == [
        {"name": "mocha-timit/fsew0_001",
         "why": "fsew0_001.lab:2: label 'qq' is not in mocha-timit's phone set (ema_corpora.json)"},
        {"name": "mocha-timit/fsew0_999", "why": "no transcript for it in ema_corpora.json"},
        {"name": "other-corpus/fsew0_001",
         "why": "no column layout for the corpus 'other-corpus' in ema_corpora.json"}]


def test_the_evaluation_lists_skipped_recordings_on_one_line_each(tmp_path, capsys):
    _recording(tmp_path / "data" / "mocha-timit", lab=False)
    code = real_lips.main(["--data", str(tmp_path / "data"), "--out", str(tmp_path / "out"),
                           "--head", "unused.usda"])
    out = capsys.readouterr().out
    assert code == 0  # nothing judged, nothing missed
    assert "  mocha-timit/fsew0_001  skipped: no phone labels (fsew0_001.lab beside it)" in out
    assert not (tmp_path / "out").exists()


def test_audio_that_will_not_align_is_skipped_with_the_aligners_reason(tmp_path, repo_root):
    _recording(tmp_path / "mocha-timit")  # silence where the words should be
    report = real_lips.evaluate(repo_root / "sample_stages" / "head" / "head.usdc",
                                tmp_path / "work", data=tmp_path)
    assert report["recordings"] == []
    (skipped,) = report["skipped"]
    assert skipped["name"] == "mocha-timit/fsew0_001"
    assert skipped["why"].endswith("the audio is silent (RMS -inf dBFS): nothing to align the "
                                   "transcript to")


# --- targets --------------------------------------------------------------------------------

def _judged(r: float, lag: int, closures: list) -> dict:
    row = {"r": r, "lag_ms": lag, "r_at_lag": r, "closures": closures}
    return {"recordings": [{"curves": {"diviseme": row}}]}


def test_the_targets_judge_r_lag_and_every_closure():
    assert real_lips.apply_targets(_judged(0.7, 20, [{"diff_ms": -40.0}])) is True
    low = _judged(0.59, 0, [])
    assert real_lips.apply_targets(low) is False
    assert low["recordings"][0]["missed"] == ["r 0.59 < 0.6"]
    late = _judged(0.8, -40, [{"diff_ms": 10.0}, {"diff_ms": 60.0}])
    assert real_lips.apply_targets(late) is False
    assert late["recordings"][0]["missed"] == ["lag -40 ms outside +-30 ms",
                                               "1 of 2 closures more than 50 ms from the speaker's"]


# --- fsew0_001, end to end ------------------------------------------------------------------

@pytest.fixture(scope="module")
def evaluated(shared_data, repo_root, tmp_path_factory):
    folder = tmp_path_factory.mktemp("real-lips")
    report = real_lips.evaluate(repo_root / "sample_stages" / "head" / "head.usdc", folder,
                                data=shared_data / "ema", plots=folder)
    return report, folder


def test_fsew0_001_is_reported_for_all_three_curves(evaluated):
    report, folder = evaluated
    assert report["skipped"] == []
    (entry,) = report["recordings"]
    assert (entry["corpus"], entry["name"], entry["fps"]) == ("mocha-timit", "fsew0_001", 100)
    assert 15.5 < entry["closed_mm"] < 16.5
    assert entry["bilabials"] == 0
    assert list(entry["curves"]) == ["diviseme", "cohen-massaro", "loudness"]
    for row in entry["curves"].values():
        assert -1.0 <= row["r"] <= row["r_at_lag"] <= 1.0
        assert row["lag_ms"] % 10 == 0 and abs(row["lag_ms"]) <= 100
        assert row["r_by_lag_ms"][str(row["lag_ms"])] == row["r_at_lag"]
        assert len(row["r_by_lag_ms"]) == 21
        assert row["closures"] == []
    n = len(entry["series"]["time_s"])
    assert n == 133 + 20  # 0.35-1.67 s at 100 fps, and 100 ms either side for the lags
    assert all(len(v) == n for v in entry["series"].values())


def test_the_loudness_baseline_correlates_with_the_speaker(evaluated):
    (entry,) = evaluated[0]["recordings"]
    assert entry["curves"]["loudness"]["r"] == pytest.approx(LOUDNESS_R, abs=0.02)


def test_the_speakers_lips_by_class_are_read_at_each_labelled_phone(evaluated):
    (entry,) = evaluated[0]["recordings"]
    rows = entry["classes"]

    def holding(symbol):  # the rows of the classes (or the phoneme) that take it
        found = [c for c in rows if symbol in c["phonemes"]]
        assert found, symbol
        return found

    # every labelled phone of speech is counted once in each class that takes it
    spoken = [p for p in ema_data.read_recording(
        Path(entry["ema"]), "mocha-timit", _spec()).phones if p.symbol != ema_data.PAUSE]
    for symbol in {p.symbol for p in spoken}:
        for c in holding(symbol):
            assert c["phones"] == sum(p.symbol in c["phonemes"] for p in spoken)
    assert all(c["labels"] == ["dh"] for c in holding("D"))
    # a class of i: alone reads both of its labels; a class of many vowels reads them too
    assert [c["labels"] for c in holding("i:") if c["phonemes"] == ["i:"]] == [["ii", "iy"]]
    assert all({"ii", "iy"} <= set(c["labels"]) for c in holding("i:"))
    for c in rows:
        assert 0.0 <= c["min_mm"] <= c["median_mm"] <= c["max_mm"] < 20.0
    # her lips narrow for the /w/ of "was": the least open of the labelled phones
    assert min(c["min_mm"] for c in holding("w")) == min(c["min_mm"] for c in rows)


def test_the_picture_and_the_tables_are_written(evaluated):
    report, folder = evaluated
    (entry,) = report["recordings"]
    picture = folder / "real-lips-fsew0_001.png"
    assert entry["plot"] == str(picture)
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and picture.stat().st_size > 20_000
    real_lips.apply_targets(report)
    out = io.StringIO()
    real_lips.print_tables(report, out)
    text = out.getvalue()
    for name in ("diviseme", "cohen-massaro", "loudness"):
        assert f"mocha-timit/fsew0_001  {name}" in text
    assert text.count("no bilabial") == 3
    assert ("MISSED" in text) == (not entry["ok"])
