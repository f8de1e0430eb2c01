"""diviseme batch: one folder a row, skipping what is current, reporting every row."""

from __future__ import annotations

import json

import pytest
from batch_fixtures import phoneme_manifest, tiny_head, tree
from pxr import Sdf

from diviseme.batch.manifest import read_manifest
from diviseme.batch.row import Options
from diviseme.batch.runner import run_batch
from diviseme.console import main as cli


@pytest.fixture(scope="module")
def head(tmp_path_factory):
    return tiny_head(tmp_path_factory.mktemp("head") / "head.usda")


@pytest.fixture
def manifest(tmp_path, head):
    return phoneme_manifest(tmp_path / "in", 5, head=head)


def test_when_batch_runs_then_each_row_gets_its_layers_and_a_report(tmp_path, manifest):
    out = tmp_path / "out"
    report = run_batch(read_manifest(manifest), out, jobs=2)
    assert [r["status"] for r in report.rows] == ["ok"] * 5
    for n in range(5):
        folder = out / f"line_{n:04d}"
        assert sorted(p.name for p in folder.iterdir()) == ["row.json", "shot.anim.usdc", "shot.usda"]
        text = Sdf.Layer.OpenAsAnonymous(str(folder / "shot.anim.usdc")).ExportToString()
        assert "SpeechAnim" in text and "blendShapeWeights.timeSamples" in text
    doc = json.loads((out / "report.json").read_text())
    assert doc["schema"] == "diviseme.BatchReport.1"
    assert doc["counts"] == {"ok": 5, "skipped": 0, "failed": 0}
    assert [r["id"] for r in doc["rows"]] == [f"line_{n:04d}" for n in range(5)]
    # rows ran on the pool's processes, each of which imported the libraries once
    workers = {r["worker"] for r in doc["rows"]}
    assert 1 <= len(workers) <= 2
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no staging left


def test_when_nothing_changed_then_every_row_is_skipped(tmp_path, manifest):
    out = tmp_path / "out"
    run_batch(read_manifest(manifest), out, jobs=1)
    before = tree(out)
    report = run_batch(read_manifest(manifest), out, jobs=1)
    assert report.count("skipped") == 5 and report.count("ok") == 0
    assert tree(out) == before


@pytest.mark.parametrize("jobs", [1, 2])
def test_when_forced_then_current_rows_are_built_again(tmp_path, manifest, jobs):
    out = tmp_path / "out"
    run_batch(read_manifest(manifest), out, jobs=1)
    before = {n: (out / f"line_{n:04d}" / "shot.anim.usdc").stat().st_ino for n in range(5)}
    report = run_batch(read_manifest(manifest), out, jobs=jobs, force=True)
    assert report.count("ok") == 5 and report.count("skipped") == 0
    for n in range(5):
        layer = out / f"line_{n:04d}" / "shot.anim.usdc"
        # a fresh folder was swapped in: a new file, with the same bytes as a clean build
        assert layer.stat().st_ino != before[n]
    clean = tmp_path / "clean"
    run_batch(read_manifest(manifest), clean, jobs=1)
    assert ((out / "line_0002" / "shot.anim.usdc").read_bytes()
            == (clean / "line_0002" / "shot.anim.usdc").read_bytes())


def test_when_one_input_changes_then_only_its_row_is_rebuilt(tmp_path, manifest):
    out = tmp_path / "out"
    run_batch(read_manifest(manifest), out, jobs=1)
    changed = manifest.parent / "lines" / "line_0003.json"
    changed.write_text(changed.read_text().replace('"duration": 0.1}', '"duration": 0.3}', 1))
    report = run_batch(read_manifest(manifest), out, jobs=1)
    status = {r["id"]: r["status"] for r in report.rows}
    assert status.pop("line_0003") == "ok"
    assert set(status.values()) == {"skipped"}


def test_when_a_setting_changes_then_the_row_is_rebuilt(tmp_path, manifest):
    out = tmp_path / "out"
    run_batch(read_manifest(manifest), out, jobs=1)
    report = run_batch(read_manifest(manifest, {"fps": "30"}), out, jobs=1)
    assert report.count("ok") == 5
    assert "timeCodesPerSecond = 30" in (out / "line_0000" / "shot.usda").read_text()


def test_when_an_output_is_deleted_then_its_row_is_rebuilt(tmp_path, manifest):
    out = tmp_path / "out"
    run_batch(read_manifest(manifest), out, jobs=1)
    (out / "line_0002" / "shot.anim.usdc").unlink()
    report = run_batch(read_manifest(manifest), out, jobs=1)
    assert [r["id"] for r in report.rows if r["status"] == "ok"] == ["line_0002"]
    assert (out / "line_0002" / "shot.anim.usdc").is_file()


def test_when_run_twice_into_two_folders_then_layers_are_byte_identical(tmp_path, manifest):
    a = run_batch(read_manifest(manifest), tmp_path / "a", jobs=2)
    b = run_batch(read_manifest(manifest), tmp_path / "b", jobs=1)
    assert a.failed == b.failed == 0
    first, second = tree(tmp_path / "a"), tree(tmp_path / "b")
    assert first == second
    layer = first["line_0000/shot.anim.usdc"]  # a crate keeps its strings as they are
    assert str(tmp_path).encode() not in layer and b"/tmp" not in layer


def test_when_one_row_fails_then_the_others_finish_and_the_exit_code_says_so(tmp_path, head,
                                                                             capsys):
    folder = tmp_path / "in"
    manifest = phoneme_manifest(folder, 3, head=head)
    (folder / "lines" / "line_0001.json").write_text(
        '{"schema": "diviseme.Utterance.1", "phonemes": [{"symbol": "qq", "duration": 0.1}]}')
    out = tmp_path / "out"
    code = cli(["batch", str(manifest), "-o", str(out), "--jobs", "2"])
    assert code == 1
    doc = json.loads((out / "report.json").read_text())
    status = {r["id"]: (r["status"], r["error"]) for r in doc["rows"]}
    assert status["line_0000"] == ("ok", None) and status["line_0002"] == ("ok", None)
    assert status["line_0001"][0] == "failed" and "qq" in status["line_0001"][1]
    assert not (out / "line_0001").exists()
    summary = capsys.readouterr().out
    assert "failed   line_0001" in summary and "1 failed" in summary


def test_when_manifest_is_bad_then_nothing_is_written(tmp_path, head, capsys):
    folder = tmp_path / "in"
    manifest = phoneme_manifest(folder, 2, head=head)
    manifest.write_text(manifest.read_text() + "../escape,lines/line_0000.json," + str(head) + "\n")
    out = tmp_path / "out"
    assert cli(["batch", str(manifest), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "1 problem in the manifest; nothing was run" in err and "row 3 (line 4)" in err
    assert not out.exists()


def test_when_dry_run_then_it_lists_runs_and_skips_and_writes_nothing(tmp_path, manifest, capsys):
    out = tmp_path / "out"
    run_batch(read_manifest(manifest), out, jobs=1)
    (manifest.parent / "lines" / "line_0004.json").write_text(
        (manifest.parent / "lines" / "line_0000.json").read_text())
    before = tree(out, skip=())
    assert cli(["batch", str(manifest), "-o", str(out), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[4].split() == ["run", "line_0004", "inputs", "or", "settings", "changed"]
    assert [ln.split()[0] for ln in lines[:4]] == ["skip"] * 4
    assert lines[-1] == "5 rows: 1 would run, 4 current (skipped)"
    assert tree(out, skip=()) == before


def test_when_validate_is_asked_then_rows_are_validated_and_recorded(tmp_path, manifest):
    out = tmp_path / "out"
    report = run_batch(read_manifest(manifest), out, Options(validate=True), jobs=1)
    assert report.failed == 0
    record = json.loads((out / "line_0000" / "row.json").read_text())
    assert record["validated"] is True
    # a later run without --validate finds the rows current; with it, too
    assert run_batch(read_manifest(manifest), out, jobs=1).count("skipped") == 5
    assert run_batch(read_manifest(manifest), out, Options(validate=True), jobs=1).count("skipped") == 5


def test_when_sample_manifest_runs_then_every_input_kind_builds_the_same_twice(tmp_path, repo_root,
                                                                            head):
    manifest = read_manifest(repo_root / "sample_stages" / "batch" / "manifest.csv",
                             {"head": str(head)})
    report = run_batch(manifest, tmp_path / "a" / "out", Options(validate=True), jobs=2)
    assert report.failed == 0, report.rows
    out = tmp_path / "a" / "out"
    assert (out / "good_morning" / "audio.wav").stat().st_size > 1000  # text: eSpeak NG's audio
    assert '@./audio.wav@' in (out / "good_morning" / "shot.usda").read_text()
    sync = out / "thank_you"  # audio + transcript: aligned, audio carried into the folder
    assert (sync / "audio.wav").read_bytes() == (manifest.folder / "lines/thank_you.wav").read_bytes()
    assert "startTimeCode = 1\n" in (out / "fish_and_chips" / "shot.usda").read_text()
    assert run_batch(manifest, tmp_path / "b" / "out", Options(validate=True), jobs=1).failed == 0
    assert tree(out) == tree(tmp_path / "b" / "out")


def test_when_audio_rows_have_no_transcript_then_speech_is_recognised_and_noise_refused(
        tmp_path, shared_data, head):
    """A real recording without a transcript syncs as ``diviseme sync TAKE.wav`` does, layer
    for layer; white noise beside it fails its own row with sync's refusal and writes nothing."""
    pytest.importorskip("pocketsphinx")
    import numpy as np

    from diviseme.speech.audio import write_wav

    take = shared_data / "audio" / "arctic_a0009.wav"
    noise = tmp_path / "noise.wav"
    write_wav(noise, (0.1 * np.random.default_rng(3).standard_normal(48000)).astype(np.float32),
              16000, bits=16)
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(f"id,audio,head\ntake,{take},{head}\nnoise,{noise},{head}\n")
    out = tmp_path / "out"
    report = run_batch(read_manifest(manifest), out, jobs=1)
    rows = {r["id"]: r for r in report.rows}
    assert rows["take"]["status"] == "ok", rows["take"]
    assert rows["noise"]["status"] == "failed"
    assert "does not sound like speech" in rows["noise"]["error"], rows["noise"]["error"]
    assert not (out / "noise").exists()
    assert (out / "take" / "audio.wav").read_bytes() == take.read_bytes()
    shot = tmp_path / "cli" / "shot.usda"
    assert cli(["sync", str(take), "--head", str(head), "-o", str(shot), "-q"]) == 0

    def animation(path):  # the layer less its provenance (where the audio was read from)
        layer = Sdf.Layer.OpenAsAnonymous(str(path))
        layer.customLayerData = {}
        return layer.ExportToString()

    layer = animation(out / "take" / "shot.anim.usdc")
    assert "blendShapeWeights.timeSamples" in layer
    assert layer == animation(tmp_path / "cli" / "shot.anim.usdc")
