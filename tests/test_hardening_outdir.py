"""OUTDIR safety: links are never followed, a user's files stay, one batch at a time."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest
from batch_fixtures import phoneme_manifest, tiny_head

from diviseme.batch.lock import lock_name, outdir_lock
from diviseme.batch.manifest import read_manifest
from diviseme.batch.row import _write_record
from diviseme.batch.runner import run_batch
from diviseme.console import main as cli
from diviseme.errors import DivisemeError, ManifestError


@pytest.fixture(scope="module")
def head(tmp_path_factory):
    return tiny_head(tmp_path_factory.mktemp("head") / "head.usda")


@pytest.fixture
def manifest(tmp_path, head):
    return phoneme_manifest(tmp_path / "in", 2, head=head)


def snapshot(folder):
    """Every path under ``folder`` (links as links) with its mode and bytes."""
    out = {}
    for top, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = os.path.join(top, name)
            info = os.lstat(path)
            data = open(path, "rb").read() if os.path.isfile(path) and not os.path.islink(path) else None
            out[os.path.relpath(path, folder)] = (info.st_mode, data)
    return out


def test_when_a_row_folder_is_a_link_then_the_row_fails_and_nothing_behind_it_is_touched(
        tmp_path, manifest, capsys):
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / ".keep+tmp1").mkdir(parents=True)
    (elsewhere / ".keep+tmp1" / "precious.txt").write_text("keep me\n")
    (elsewhere / ".x+old1").mkdir()
    before = snapshot(elsewhere)
    out = tmp_path / "out"
    out.mkdir()
    (out / "line_0000").symlink_to(elsewhere)
    assert cli(["batch", str(manifest), "-o", str(out), "--jobs", "1"]) == 1
    stdout = capsys.readouterr().out
    failed = [line for line in stdout.splitlines() if line.startswith("failed")]
    assert len(failed) == 1 and "line_0000" in failed[0]
    assert "the row folder is a symbolic link" in failed[0]
    assert snapshot(elsewhere) == before
    assert (out / "line_0000").is_symlink()
    assert not [p.name for p in out.iterdir() if p.name.startswith(".line_0000")]
    assert (out / "line_0001" / "row.json").is_file()  # the other row is built


def test_when_a_row_holds_a_link_to_a_private_file_then_it_is_neither_chmodded_nor_recorded(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("private\n")
    os.chmod(secret, 0o600)
    row = tmp_path / "out" / "hello"
    row.mkdir(parents=True)
    (row / "shot.usda").write_text("#usda 1.0\n")
    (row / "evil").symlink_to(secret)
    (row / "renders").mkdir()
    (row / "renders" / "inside").symlink_to(tmp_path)  # a linked folder is not walked either
    record = {}
    _write_record(row, record)
    assert os.stat(secret).st_mode & 0o777 == 0o600
    assert record["outputs"] == {"shot.usda": len("#usda 1.0\n")}
    assert json.loads((row / "row.json").read_text())["outputs"] == {"shot.usda": 10}


def test_when_a_users_file_stands_where_a_row_folder_goes_then_the_row_fails_and_the_file_stays(
        tmp_path, manifest):
    out = tmp_path / "out"
    out.mkdir()
    (out / "line_0001").write_text("my notes\n")
    report = run_batch(read_manifest(manifest), out, jobs=1)
    status = {r["id"]: (r["status"], r["error"]) for r in report.rows}
    assert status["line_0000"] == ("ok", None)
    assert status["line_0001"][0] == "failed"
    assert "a file stands where the row folder goes" in status["line_0001"][1]
    assert (out / "line_0001").read_text() == "my notes\n"
    assert not [p.name for p in out.iterdir() if "+old" in p.name or "+tmp" in p.name]


def test_when_a_leftover_old_folder_is_a_link_then_only_the_link_is_removed(tmp_path, manifest):
    target = tmp_path / "target"
    target.mkdir()
    (target / "file.txt").write_text("stays\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".line_0000+old1234").symlink_to(target)
    (out / "line_0001").mkdir()
    (out / "line_0001" / ".renders+tmp99").symlink_to(target)
    report = run_batch(read_manifest(manifest), out, jobs=1)
    assert report.failed == 0
    assert not os.path.lexists(out / ".line_0000+old1234")
    assert not os.path.lexists(out / "line_0001" / ".renders+tmp99")
    assert (target / "file.txt").read_text() == "stays\n"


def test_when_a_row_renders_folder_is_a_link_then_the_row_is_refused_naming_it(tmp_path, manifest):
    out = tmp_path / "out"
    run_batch(read_manifest(manifest), out, jobs=1)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "line_0000" / "renders").symlink_to(elsewhere)
    report = run_batch(read_manifest(manifest), out, jobs=1, force=True)
    row = report.rows[0]
    assert row["status"] == "failed"
    assert "renders folder is a symbolic link" in row["error"] and "line_0000/renders" in row["error"]
    assert list(elsewhere.iterdir()) == []


@pytest.fixture
def live_pid():
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    yield holder.pid
    holder.kill()
    holder.wait()


def plant_lock(out, pid, name=".batch.lock", host=None):
    out.mkdir(exist_ok=True)
    (out / name).write_text(json.dumps({"schema": "diviseme.BatchLock.1", "pid": pid,
                                        "host": host or socket.gethostname(),
                                        "started": "2026-01-01T00:00:00+00:00"}))


def test_when_another_batch_holds_the_outdir_then_batch_refuses_naming_it_and_writes_nothing(
        tmp_path, manifest, live_pid, capsys):
    out = tmp_path / "out"
    plant_lock(out, live_pid)
    assert cli(["batch", str(manifest), "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert f"another batch is writing this folder: process {live_pid} on {socket.gethostname()}" in err[0]
    assert sorted(p.name for p in out.iterdir()) == [".batch.lock"]


def test_when_the_lock_holder_has_ended_then_the_stale_lock_is_taken_over_and_released(
        tmp_path, manifest):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    out = tmp_path / "out"
    plant_lock(out, gone.pid)
    report = run_batch(read_manifest(manifest), out, jobs=1)
    assert report.count("ok") == 2
    assert not (out / ".batch.lock").exists()


def test_when_a_shard_runs_then_a_whole_run_is_refused_but_another_shard_is_not(tmp_path, live_pid):
    out = tmp_path / "out"
    plant_lock(out, live_pid, lock_name((1, 2)))
    with pytest.raises(DivisemeError, match="holds .batch.shard-1-of-2.lock"):
        with outdir_lock(out, None):
            pass
    with outdir_lock(out, (2, 2)) as path:
        assert path.name == ".batch.shard-2-of-2.lock" and path.is_file()
    assert not path.exists()


def test_when_a_folder_is_named_report_json_then_rows_are_built_and_the_last_line_says_why(
        tmp_path, manifest, capsys):
    out = tmp_path / "out"
    (out / "report.json").mkdir(parents=True)
    assert cli(["batch", str(manifest), "-o", str(out), "--jobs", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("diviseme batch: error: ") and "report.json" in err[-1]
    assert "cannot write the batch report" in err[-1]
    assert (out / "line_0000" / "row.json").is_file()


def test_when_an_id_names_a_shard_report_then_the_manifest_is_refused(tmp_path, head):
    manifest = phoneme_manifest(tmp_path / "in", 1, head=head)
    manifest.write_text(manifest.read_text().replace("line_0000,", "report.shard-1-of-2.json,", 1))
    with pytest.raises(ManifestError, match="report.shard-1-of-2.json' cannot name a folder"):
        read_manifest(manifest)


def test_when_two_batches_start_on_one_outdir_then_no_row_fails_and_a_loser_names_the_lock(
        tmp_path, head):
    manifest = phoneme_manifest(tmp_path / "in", 6, head=head)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "diviseme", "batch", str(manifest), "-o", str(out), "-j", "1"]
    runs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    results = [(run.wait(timeout=300), *run.communicate()) for run in runs]
    for code, stdout, stderr in results:
        assert not [line for line in stdout.splitlines() if line.startswith("failed")]
        if code != 0:
            assert code == 1
            assert stderr.strip().splitlines()[-1].startswith(
                "diviseme batch: error: ") and "another batch is writing this folder" in stderr
    assert any(code == 0 for code, _, _ in results)
    report = json.loads((out / "report.json").read_text())
    assert report["counts"]["failed"] == 0
    assert not (out / ".batch.lock").exists()


def test_a_lock_appears_whole_so_a_second_run_never_takes_it_for_a_killed_ones(tmp_path,
                                                                                monkeypatch):
    # the race: a lock created empty and written after could be read, between the two, as
    # the leftover of a killed run, removed and taken, and both runs would write the folder
    seen = []
    real_link = os.link

    def link(src, dst):
        seen.append(json.loads(open(src, encoding="utf-8").read()))  # whole before it shows
        return real_link(src, dst)

    monkeypatch.setattr(os, "link", link)
    with outdir_lock(tmp_path) as path:
        assert seen and seen[0]["pid"] == os.getpid()
        assert json.loads(path.read_text())["pid"] == os.getpid()
        assert sorted(p.name for p in tmp_path.iterdir()) == [lock_name(None)]  # no draft left
        with pytest.raises(DivisemeError, match="another batch is writing this folder"):
            with outdir_lock(tmp_path):
                pass
    assert not list(tmp_path.iterdir())
