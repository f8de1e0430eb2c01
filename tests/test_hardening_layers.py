"""Hostile layers and inputs: nesting past USD's stack, FIFOs, devices and sockets, refused in one line."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from pxr import Sdf

from diviseme.console import main as cli
from diviseme.usd.layer_guard import MAX_NESTING, text_nesting

ROOT = Path(__file__).resolve().parents[1]
HEAD = ROOT / "sample_stages" / "head" / "head.usdc"
LINE = ROOT / "sample_stages" / "shots" / "affluence" / "input.json"
DEPTH = 20_000  # USD's validators crashed at this depth (exit 139); its parser at 100,000
FIFO_SAYS = "is a FIFO (named pipe), not a regular file; diviseme reads inputs only from " \
    "regular files (a pipe or device could block or never end)"


def nested_layer(path: Path, depth: int = DEPTH) -> Path:
    """A layer whose customLayerData nests ``depth`` dictionaries."""
    body = "".join("dictionary d = {\n" for _ in range(depth)) + "}\n" * depth
    path.write_text(f"#usda 1.0\n(\n    customLayerData = {{\n{body}    }}\n)\n\n"
                    "def Xform \"World\"\n{\n}\n")
    return path


def _one_line(capsys) -> str:
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    err = captured.err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_when_a_layer_nests_dictionaries_20000_deep_then_validate_refuses_it_in_one_line(
        tmp_path, capsys):
    layer = nested_layer(tmp_path / "deep.usda")
    assert cli(["validate", str(layer), "-q"]) == 1
    assert _one_line(capsys) == (
        f"diviseme validate: error: {layer}: line {DEPTH + 3}: brackets (prims, dictionaries "
        f"or values) nest more than {MAX_NESTING} deep ({DEPTH + 2}); USD's reader would "
        "overflow its stack on it, so it is not opened")


def test_when_a_crate_layer_nests_dictionaries_then_validate_refuses_it_naming_the_field(
        tmp_path, capsys):
    depth = 3 * MAX_NESTING  # USD's crate writer takes 12 s for 20,000 levels, 0.3 s for this
    text = Sdf.Layer.FindOrOpen(str(nested_layer(tmp_path / "deep.usda", depth)))
    crate = tmp_path / "deep.usdc"
    assert text.Export(str(crate))
    assert cli(["validate", str(crate), "-q"]) == 1
    assert _one_line(capsys) == (
        f"diviseme validate: error: {crate}: </> customLayerData nests dictionaries "
        f"{depth + 1} deep, more than {MAX_NESTING}; USD's validators and its conversion to "
        "Python would overflow their stack on it, so it is not used")


def test_when_a_sublayer_nests_too_deep_then_the_stage_over_it_is_refused_naming_it(
        tmp_path, capsys):
    deep = nested_layer(tmp_path / "deep.usda")
    top = tmp_path / "top.usda"
    top.write_text("#usda 1.0\n(\n    subLayers = [@./deep.usda@]\n)\n")
    assert cli(["head", "check", str(top), "-q"]) == 1
    assert _one_line(capsys).startswith(f"diviseme head check: error: {deep}: line {DEPTH + 3}: ")


def test_when_prims_nest_past_the_limit_then_generate_refuses_the_head(tmp_path, capsys):
    depth = MAX_NESTING + 1
    head = tmp_path / "head.usda"
    head.write_text("#usda 1.0\n" + "".join(f'def Xform "P{i}"\n{{\n' for i in range(depth))
                    + "}\n" * depth)
    out = tmp_path / "shot" / "shot.usda"
    assert cli(["generate", str(LINE), "--head", str(head), "-o", str(out), "-q"]) == 1
    assert _one_line(capsys).startswith(f"diviseme generate: error: {head}: line {2 * depth + 1}: "
                                        f"brackets (prims, dictionaries or values) nest more "
                                        f"than {MAX_NESTING} deep ({depth})")
    assert not out.parent.exists()


def test_when_strings_hold_closing_brackets_then_the_nesting_beyond_them_still_counts(tmp_path):
    path = tmp_path / "hidden.usda"
    path.write_text('#usda 1.0\n(\n    doc = "' + "}" * 5000 + '"\n)\n'
                    + "def \"A\" {\n" * 3000 + "}\n" * 3000)
    assert text_nesting(path)[0] == 3000
    text = tmp_path / "head.usda"  # the sample head is a crate: read as text, it
    assert Sdf.Layer.FindOrOpen(str(HEAD)).Export(str(text))  # nests a few levels
    assert text_nesting(text)[0] < 20


def test_when_nesting_is_refused_then_a_good_layer_still_validates(tmp_path, capsys):
    assert cli(["validate", str(nested_layer(tmp_path / "deep.usda")), "-q"]) == 1
    capsys.readouterr()
    assert cli(["validate", str(HEAD), "-q"]) == 0


@pytest.fixture
def fifo(tmp_path):
    """A FIFO factory; readers still blocking on one after 20 s are released (with no data,
    again and again: a reader may retry) and the test fails, instead of hanging the suite."""
    made, released, done = [], [], threading.Event()

    def make(name: str) -> Path:
        path = tmp_path / name
        os.mkfifo(path)
        made.append(path)
        return path

    def release():
        if done.wait(20.0):
            return
        while not done.wait(0.1):
            for path in made:
                try:
                    os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
                    released.append(path)  # someone was blocked reading it
                except OSError:
                    pass  # no reader waiting: nothing to release

    watchdog = threading.Thread(target=release, daemon=True)
    watchdog.start()
    yield make
    done.set()
    watchdog.join()
    assert released == [], f"a reader blocked on {sorted(set(map(str, released)))}"


@pytest.mark.parametrize("command", [
    ["validate", "-q"], ["head", "check"], ["head", "landmarks", "-o", "{tmp}/lm.usda"],
    ["generate", str(LINE), "-o", "{tmp}/shot/shot.usda", "--head"],
    ["render", "-o", "{tmp}/renders"], ["measure"],
])
def test_when_a_usd_file_is_a_fifo_then_the_command_refuses_it_at_once(
        tmp_path, capsys, fifo, command):
    head = fifo("head.usda")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in command]
    argv.append(str(head)) if command[0] == "generate" else argv.insert(
        2 if command[0] == "head" else 1, str(head))
    assert cli(argv) == 1
    name = " ".join(command[:2]) if command[0] == "head" else command[0]
    assert _one_line(capsys) == f"diviseme {name}: error: {head}: {FIFO_SAYS}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["head.usda"]


def test_when_a_sublayer_is_a_fifo_then_the_stage_is_refused_naming_it(tmp_path, capsys, fifo):
    under = fifo("under.usda")
    top = tmp_path / "top.usda"
    top.write_text("#usda 1.0\n(\n    subLayers = [@./under.usda@]\n)\n")
    assert cli(["validate", str(top), "-q"]) == 1
    assert _one_line(capsys) == f"diviseme validate: error: {under}: {FIFO_SAYS}"


@pytest.mark.parametrize("command", [
    ["generate", "{input}", "-o", "{tmp}/shot/shot.usda"],
    ["tracks", "{input}", "-o", "{tmp}/tracks.csv"],
])
def test_when_a_phoneme_file_is_a_fifo_then_it_is_refused(tmp_path, capsys, fifo, command):
    source = fifo("line.json")
    argv = [a.replace("{input}", str(source)).replace("{tmp}", str(tmp_path)) for a in command]
    assert cli(argv) == 1
    assert _one_line(capsys) == f"diviseme {command[0]}: error: {source}: {FIFO_SAYS}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["line.json"]


def test_when_a_mapping_is_a_fifo_then_head_check_refuses_it(tmp_path, capsys, fifo):
    mapping = fifo("mapping.json")
    assert cli(["head", "check", str(HEAD), "--mapping", str(mapping), "-q"]) == 1
    assert _one_line(capsys) == f"diviseme head check: error: {mapping}: {FIFO_SAYS}"


def test_when_a_device_is_given_as_the_phoneme_file_then_it_is_refused(tmp_path, capsys):
    assert cli(["tracks", "/dev/zero", "--format", "json", "-o", str(tmp_path / "t.csv")]) == 1
    assert _one_line(capsys) == ("diviseme tracks: error: /dev/zero: is a character device, not "
                                 "a regular file; diviseme reads inputs only from regular files "
                                 "(a pipe or device could block or never end)")
    assert list(tmp_path.iterdir()) == []


def test_when_a_socket_is_named_as_the_head_then_it_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a short relative name: socket paths are limited to 108 bytes
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        server.bind("head.usda")
        assert cli(["head", "check", "head.usda"]) == 1
        assert _one_line(capsys) == ("diviseme head check: error: head.usda: is a socket, not "
                                     "a regular file; diviseme reads inputs only from regular "
                                     "files (a pipe or device could block or never end)")
    finally:
        server.close()


def test_when_a_texture_is_a_fifo_then_render_reads_it_as_unreadable_at_once(tmp_path):
    # in a child process: OpenImageIO, once it opens a FIFO, cannot be released from here
    texture = tmp_path / "skin.png"
    os.mkfifo(texture)
    code = ("import sys; from pxr import Usd; from diviseme.render.materials import _read_linear; "
            "print(_read_linear(sys.argv[1], 'sRGB', None, Usd.TimeCode.Default()))")
    done = subprocess.run([sys.executable, "-c", code, str(texture)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "None"


def test_when_a_fifo_was_refused_then_a_good_head_still_checks(tmp_path, capsys, fifo):
    assert cli(["head", "check", str(fifo("head.usda")), "-q"]) == 1
    capsys.readouterr()
    assert cli(["head", "check", str(HEAD), "-q"]) == 0


def test_when_a_layer_is_counted_in_small_chunks_then_depth_and_offset_are_the_same(
        tmp_path, monkeypatch):
    from diviseme.usd import layer_guard

    text = ('#usda 1.0\n( customLayerData = { string s = ")))]]" } )\n'
            + "def X {\n" * 40 + "}\n" * 40 + "[[[{" + "(" * 30 + ")" * 30 + "}]]]\n")
    path = tmp_path / "nest.usda"
    path.write_text(text)
    whole = layer_guard.text_nesting(path)
    for chunk in (1, 2, 7, 64):
        monkeypatch.setattr(layer_guard, "_CHUNK", chunk)
        assert layer_guard.text_nesting(path) == whole
    assert whole == (40, text.index("def X {\n" * 40) + 8 * 40 - 2)
