"""Environmental failures (full disk, read-only, folders in the way, long names) end in one line."""

from __future__ import annotations

import errno
import os
import subprocess
from pathlib import Path

import pytest

from diviseme.console import main as cli

SAMPLE = Path(__file__).resolve().parents[1] / "sample_stages" / "shots" / "affluence" / "input.json"


def one_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith(f"diviseme {command}: error: "), err
    assert not [line for line in err if "Traceback" in line or line.startswith(("Warning:", "Error"))]
    return err[-1]


def everything(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture
def small_disk(tmp_path):
    """A 64 KiB tmpfs, filled to ``room`` free bytes by ``fill(room)``; skipped where mount is refused."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {done.stderr.strip() or done.returncode}")

    def fill(room: int = 0) -> None:
        stat = os.statvfs(mount)
        free = stat.f_bavail * stat.f_frsize - room
        with open(mount / "filler", "ab") as f:
            f.write(b"\0" * max(free, 0))

    yield mount, fill
    subprocess.run(["umount", str(mount)], check=False)


def test_when_the_disk_is_full_then_generate_names_the_layer_and_leaves_nothing(small_disk, capsys):
    disk, fill = small_disk
    fill()
    out = disk / "shot" / "shot.usda"
    assert cli(["generate", str(SAMPLE), "-o", str(out), "-q"]) == 1
    line = one_error(capsys, "generate")
    assert line == (f"diviseme generate: error: {disk}/shot/shot.anim.usdc: USD could not write the "
                    "layer: no space left on the device (ENOSPC)")
    assert everything(disk) == ["filler"]


def test_when_the_disk_is_full_then_tracks_names_its_output(small_disk, capsys):
    disk, fill = small_disk
    fill()
    assert cli(["tracks", str(SAMPLE), "-o", str(disk / "t.csv"), "-q"]) == 1
    assert one_error(capsys, "tracks") == (f"diviseme tracks: error: {disk}/t.csv: no space left on "
                                           "the device (ENOSPC)")
    assert everything(disk) == ["filler"]


def test_when_the_disk_fills_during_a_batch_then_rows_fail_by_name_and_the_last_line_is_the_report(
        small_disk, tmp_path, capsys):
    disk, fill = small_disk
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"id,phonemes\nhello,{SAMPLE}\nworld,{SAMPLE}\n")
    fill(20 * 1024)  # room for the lock and one row
    assert cli(["batch", str(manifest), "-o", str(disk / "out"), "-j", "1", "-q"]) == 1
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert err[-1] == f"diviseme batch: error: {disk}/out/report.json: no space left on the device (ENOSPC)"
    assert (f"{disk}/out/world/shot.anim.usdc: USD could not write the layer: no space left on "
            "the device (ENOSPC)") in captured.err
    assert not [line for line in err if line.startswith(("Warning:", "Error", "Traceback"))]
    names = everything(disk / "out")
    assert not [n for n in names if "+tmp" in n or "+old" in n or n.endswith(".lock")]
    assert (disk / "out" / "hello" / "row.json").is_file()


def test_when_outdir_is_read_only_then_batch_fails_once_with_erofs(small_disk, tmp_path, capsys):
    disk, _ = small_disk
    (disk / "out").mkdir()
    subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"id,phonemes\nhello,{SAMPLE}\n")
    assert cli(["batch", str(manifest), "-o", str(disk / "out")]) == 1
    assert one_error(capsys, "batch") == (f"diviseme batch: error: {disk}/out/.batch.lock: the file "
                                          "system is read-only (EROFS)")


def test_when_a_folder_stands_where_the_template_goes_then_farm_says_eisdir(tmp_path, capsys):
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"id,phonemes\nhello,{SAMPLE}\n")
    (tmp_path / "job").mkdir()
    assert cli(["farm", "openjd", str(manifest), "-o", str(tmp_path / "job")]) == 1
    assert one_error(capsys, "farm") == (f"diviseme farm: error: {tmp_path}/job: a folder stands where "
                                         "a file is wanted (EISDIR)")
    assert list((tmp_path / "job").iterdir()) == []


def test_when_a_file_stands_where_a_folder_goes_then_generate_says_enotdir(tmp_path, capsys):
    (tmp_path / "notes").write_text("mine\n")
    assert cli(["generate", str(SAMPLE), "-o", str(tmp_path / "notes" / "shot.usda"), "-q"]) == 1
    assert "a file stands where a folder is wanted (ENOTDIR)" in one_error(capsys, "generate")
    assert (tmp_path / "notes").read_text() == "mine\n"


def test_when_the_output_name_is_too_long_then_tracks_says_enametoolong(tmp_path, capsys):
    assert cli(["tracks", str(SAMPLE), "-o", str(tmp_path / ("n" * 300 + ".csv")), "-q"]) == 1
    assert "the file name is too long (ENAMETOOLONG)" in one_error(capsys, "tracks")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("code, phrase", [(errno.ENOSPC, "no space left on the device (ENOSPC)"),
                                          (errno.EACCES, "permission denied (EACCES)")])
def test_when_a_write_fails_then_the_one_line_names_the_file_and_errno(tmp_path, capsys, monkeypatch,
                                                                        code, phrase):
    import diviseme.atomic

    def refuse(*_):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(diviseme.atomic.os, "replace", refuse)
    out = tmp_path / "t.json"
    assert cli(["tracks", str(SAMPLE), "-o", str(out), "-q"]) == 1
    assert one_error(capsys, "tracks") == f"diviseme tracks: error: {out}: {phrase}"
    assert list(tmp_path.iterdir()) == []


def test_when_usd_warns_then_its_lines_are_summed_up_and_shown_only_with_debug(tmp_path):
    import sys

    layer = tmp_path / "shot.usda"
    layer.write_text('#usda 1.0\n(\n    subLayers = [@./gone.usda@]\n)\n\ndef Xform "World"\n{\n}\n')
    argv = [sys.executable, "-m", "diviseme", "validate", str(layer)]
    quiet = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    loud = subprocess.run(argv + ["--debug"], capture_output=True, text=True, timeout=120)
    assert quiet.returncode == loud.returncode == 1
    assert "cannot open" in quiet.stdout and "gone.usda" in quiet.stdout  # diviseme:LayersCompose
    assert not [line for line in quiet.stderr.splitlines() if line.startswith("Warning")]
    summary = quiet.stderr.strip().splitlines()[-1]
    assert summary.startswith("diviseme validate: USD reported ") and "gone.usda" in summary
    assert summary.endswith("(--debug shows them all)")
    assert [line for line in loud.stderr.splitlines() if line.startswith("Warning")]
