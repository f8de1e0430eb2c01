"""diviseme web writes a whole review site or nothing, and says why in one line."""

from __future__ import annotations

import json
import re
import shutil
import wave

import numpy as np
import pytest
from web_shots import built_player, shot_with_sound

from diviseme.console import web
from diviseme.speech.audio import read_audio
from diviseme.usd.shot_tracks import tracks_from_shot
from diviseme.web.review_frames import FRAMES_SCHEMA


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    built_player()
    from conftest import SHARED_DATA

    shared = SHARED_DATA if (SHARED_DATA / "SOURCES.md").is_file() else None
    return shot_with_sound(tmp_path_factory.mktemp("shot"), shared, "--no-motion")


@pytest.fixture(scope="module")
def site(shot, tmp_path_factory):
    out = tmp_path_factory.mktemp("review") / "site"
    assert web.main([str(shot), "-o", str(out), "-q"]) == 0
    return out


def test_when_the_head_names_its_shapes_as_the_aus_then_live_mode_gets_gain_one_for_each(site):
    live = json.loads((site / "frames.json").read_text())["live"]
    assert live["source"] == "DivisemeActionUnitAPI" and live["joints"] == {}
    assert live["targets"]["au09_jawOpenWide"] == [["au09_jawOpenWide", 1.0]]
    assert all(pairs == [[shape, 1.0]] for shape, pairs in live["targets"].items())
    assert len(live["targets"]) == 19  # the 13 AUs and the six living-head shapes


def test_when_the_shots_mapping_is_not_beside_it_then_the_site_says_so_and_takes_mapping(
        tmp_path, capsys):
    import shutil

    from conftest import SHARED_DATA

    from diviseme.console import say
    from diviseme.usd.mapping import MAPPINGS_DIR

    ict = SHARED_DATA / "heads" / "ict-facekit" / "ict-arkit-parts.usdc"
    if not ict.is_file():
        pytest.skip(f"the ICT-FaceKit head is not at {ict}")
    shot = tmp_path / "shot" / "shot.usda"
    mapping = shot.parent / "studio.mapping.json"  # beside the shot, as the shot names it
    shot.parent.mkdir()
    shutil.copyfile(MAPPINGS_DIR / "arkit.json", mapping)
    assert say.main(["Map it.", "--head", str(ict), "--mapping", str(mapping), "-o", str(shot),
                     "-q", "--no-motion"]) == 0
    site = tmp_path / "site"
    assert web.main([str(shot), "-o", str(site)]) == 0
    assert json.loads((site / "frames.json").read_text())["live"]["source"] == "mapping arkit"
    moved = tmp_path / "elsewhere.json"
    mapping.rename(moved)
    capsys.readouterr()
    assert web.main([str(shot), "-o", str(site)]) == 0
    err = capsys.readouterr().err
    assert "live mode drives shapes by AU name" in err and "'studio.mapping.json'" in err
    assert "give --mapping FILE" in err
    assert json.loads((site / "frames.json").read_text())["live"] is None
    # given again, the mapping poses the head live
    assert web.main([str(shot), "-o", str(site), "--mapping", str(moved), "-q"]) == 0
    assert json.loads((site / "frames.json").read_text())["live"]["targets"]["jawOpen"]
    # a --mapping that does not bind the head is an error, and the site is left as it was
    before = (site / "frames.json").read_bytes()
    assert web.main([str(shot), "-o", str(site), "--mapping", str(tmp_path / "none.json")]) != 0
    err = capsys.readouterr().err
    assert "mapping file not found" in err and "Traceback" not in err
    assert (site / "frames.json").read_bytes() == before


def test_when_a_shot_with_sound_is_written_then_the_site_holds_page_head_sound_and_frames(site):
    names = sorted(p.name for p in site.iterdir())
    assert names == [".diviseme-site.json", "assets", "audio.wav", "frames.json", "head.glb",
                     "index.html"]
    assert any(p.suffix == ".js" for p in (site / "assets").iterdir())
    html = (site / "index.html").read_text()
    assert "http://" not in html and "https://" not in html  # every asset is local
    assert (site / "head.glb").read_bytes()[:4] == b"glTF"
    assert not [p for p in site.parent.iterdir() if p.name.startswith(".")]  # no temp folders


def test_when_the_frames_file_is_read_then_it_holds_the_shots_weights_and_phonemes(site, shot):
    data = json.loads((site / "frames.json").read_text())
    tracks = tracks_from_shot(shot)
    assert data["schema"] == FRAMES_SCHEMA
    assert data["fps"] == {"num": 24, "den": 1, "value": 24.0, "label": "24"}
    assert data["channels"] == list(tracks.au_names)
    assert [r["frame"] for r in data["frames"]] == [int(f) for f in tracks.frames]
    weights = np.array([r["weights"] for r in data["frames"]])
    assert np.abs(weights - tracks.weights).max() < 1e-6
    for row in data["frames"]:
        sounding = [p for p in tracks.utterance.phones if p.start <= row["time"] < p.end]
        expected = sounding[0].symbol if sounding else ""
        assert row["phoneme"] == ("" if expected == "_" else expected)
    assert {"p", "b", "m"} & {r["phoneme"] for r in data["frames"]}
    assert data["audio"]["file"] == "audio.wav" and data["audio"]["offset"] == 0.0


def test_when_the_sound_is_copied_then_it_is_the_shots_audio_as_16_bit_wav(site, shot):
    source = read_audio(tracks_from_shot(shot).utterance.meta["audio"])
    with wave.open(str(site / "audio.wav")) as w:
        assert w.getsampwidth() == 2 and w.getframerate() == source.rate
        assert w.getnframes() == source.frames
    copied = read_audio(site / "audio.wav")
    assert np.abs(copied.samples - source.samples).max() < 1.0 / 32767 + 1e-6


def test_when_a_site_is_written_again_then_it_replaces_the_earlier_one(site, shot):
    stale = site / "frames.json"
    stale.write_text(json.dumps({"schema": FRAMES_SCHEMA, "frames": []}))
    assert web.main([str(shot), "-o", str(site), "-q"]) == 0
    assert json.loads(stale.read_text())["frames"]
    assert not [p for p in site.parent.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("case, message", [
    ("head", "not a diviseme shot"),
    ("headless", "cannot open"),
    ("silent", "the shot has no audio"),
    ("text", "not a USD file"),
    ("missing", "no such file"),
])
def test_when_the_input_is_not_a_shot_with_sound_then_one_line_says_why_and_nothing_is_written(
        repo_root, tmp_path, capsys, case, message):
    headless = tmp_path / "headless"
    headless.mkdir()
    affluence = repo_root / "sample_stages/shots/affluence"
    shutil.copyfile(affluence / "shot.anim.usdc", headless / "shot.anim.usdc")
    (headless / "shot.usda").write_text((affluence / "shot.usda").read_text()
                                        .replace("@diviseme_sample_head.usda@", "@./gone.usda@"))
    shot = {"head": repo_root / "sample_stages/head/head.usdc", "headless": headless / "shot.usda",
            "silent": repo_root / "sample_stages/shots/affluence/shot.usda",
            "text": repo_root / "README.md", "missing": tmp_path / "none.usda"}[case]
    out = tmp_path / "out" / "site"
    assert web.main([str(shot), "-o", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(shot) in err[0]
    assert not (tmp_path / "out").exists()


def test_when_the_shot_has_no_audio_and_silent_is_given_then_the_page_plays_on_a_clock(repo_root, tmp_path):
    built_player()
    out = tmp_path / "site"
    assert web.main([str(repo_root / "sample_stages/shots/affluence/shot.usda"), "-o", str(out),
                     "--silent", "-q"]) == 0
    data = json.loads((out / "frames.json").read_text())
    assert data["audio"] is None and not (out / "audio.wav").exists()
    assert len(data["frames"]) == 25


def test_when_the_output_folder_holds_other_files_then_it_is_refused_and_left_alone(shot, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    assert web.main([str(shot), "-o", str(out)]) == 1
    assert "the folder holds what diviseme web did not write (notes.txt)" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_when_the_shots_audio_file_is_gone_then_one_line_names_it(shot, tmp_path, capsys):
    moved = tmp_path / "shot"
    moved.mkdir()
    for p in shot.parent.glob("shot*.usd?"):  # the text shot and its crate animation layer
        shutil.copyfile(p, moved / p.name)
    text = (moved / "shot.usda").read_text()
    (moved / "shot.usda").write_text(re.sub(r"filePath = @[^@]*@", "filePath = @./gone.wav@", text))
    assert web.main([str(moved / "shot.usda"), "-o", str(tmp_path / "site")]) == 1
    err = capsys.readouterr().err
    assert "gone.wav" in err and "is not found" in err
    assert not (tmp_path / "site").exists()


def test_when_the_site_is_served_then_byte_ranges_seek_into_the_sound(site):
    import threading
    import urllib.error
    import urllib.request

    from diviseme.web.static_server import site_server

    server = site_server(site)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}/"
    wav = (site / "audio.wav").read_bytes()
    try:
        def get(path, header=None):
            request = urllib.request.Request(base + path, headers={"Range": header} if header else {})
            with urllib.request.urlopen(request, timeout=10) as answer:
                return answer.status, answer.headers, answer.read()

        status, headers, body = get("audio.wav", "bytes=100-199")
        assert status == 206 and body == wav[100:200]
        assert headers["Content-Range"] == f"bytes 100-199/{len(wav)}"
        assert get("audio.wav", "bytes=-10")[2] == wav[-10:]
        assert get("audio.wav", f"bytes={len(wav) - 5}-")[2] == wav[-5:]
        status, headers, body = get("head.glb")
        assert status == 200 and headers["Content-Type"] == "model/gltf-binary" and body[:4] == b"glTF"
        with pytest.raises(urllib.error.HTTPError) as refused:
            get("audio.wav", f"bytes={len(wav) + 10}-")
        assert refused.value.code == 416
    finally:
        server.shutdown()
        server.server_close()


def test_when_serve_is_given_then_the_command_prints_the_address_and_serves_the_page(shot, tmp_path):
    import re
    import subprocess
    import sys
    import urllib.request

    process = subprocess.Popen([sys.executable, "-m", "diviseme", "web", str(shot), "-o",
                                str(tmp_path / "site"), "--serve", "--port", "0", "-q"],
                               stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        url = re.search(r"http://\S+/", line).group(0)
        with urllib.request.urlopen(url, timeout=10) as answer:
            assert answer.status == 200 and b'<canvas id="picture">' in answer.read()
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_when_the_shot_has_two_characters_then_prim_path_picks_the_one_shown(repo_root, tmp_path, capsys):
    from diviseme.console import generate

    built_player()
    shot = tmp_path / "two" / "shot.usda"
    line = repo_root / "sample_stages/shots/affluence/input.json"
    other = repo_root / "sample_stages/shots/all-visemes/input.json"
    assert generate.main([str(line), "-o", str(shot), "--prim-path", "/World/chars/ann", "-q"]) == 0
    assert generate.main([str(other), "--add-to", str(shot), "--prim-path", "/World/chars/bob", "-q"]) == 0
    assert web.main([str(shot), "-o", str(tmp_path / "both"), "--silent"]) == 1
    assert "give --prim-path" in capsys.readouterr().err
    assert web.main([str(shot), "-o", str(tmp_path / "bob"), "--silent", "--prim-path",
                     "/World/chars/bob", "-q"]) == 0
    data = json.loads((tmp_path / "bob" / "frames.json").read_text())
    bob = tracks_from_shot(shot, "/World/chars/bob")
    assert len(data["frames"]) == len(bob.times)
    assert np.abs(np.array([r["weights"] for r in data["frames"]]) - bob.weights).max() < 1e-6


def test_when_two_characters_have_other_heads_then_live_mode_gets_the_gains_of_the_one_shown(
        repo_root, tmp_path):
    """Ann on the sample head (AU-named), Bob on ICT-FaceKit through the arkit mapping: each
    site's live gains are its own character's, from that character's provenance."""
    from conftest import SHARED_DATA

    from diviseme.console import generate

    ict = SHARED_DATA / "heads" / "ict-facekit" / "ict-arkit-parts.usdc"
    if not ict.is_file():
        pytest.skip(f"the ICT-FaceKit head is not at {ict}")
    built_player()
    shot = tmp_path / "two" / "shot.usda"
    line = repo_root / "sample_stages/shots/affluence/input.json"
    assert generate.main([str(line), "-o", str(shot), "--prim-path", "/World/chars/ann", "-q"]) == 0
    assert generate.main([str(line), "--add-to", str(shot), "--prim-path", "/World/chars/bob",
                          "--head", str(ict), "--mapping", "arkit", "-q"]) == 0
    sources = {}
    for name in ("ann", "bob"):
        assert web.main([str(shot), "-o", str(tmp_path / name), "--silent", "--prim-path",
                         f"/World/chars/{name}", "-q"]) == 0
        live = json.loads((tmp_path / name / "frames.json").read_text())["live"]
        sources[name] = live["source"]
    assert sources == {"ann": "DivisemeActionUnitAPI", "bob": "mapping arkit"}


def test_when_the_page_is_not_built_then_diviseme_web_builds_it_with_npm(shot, tmp_path, capsys):
    import shutil

    from diviseme.web import player

    built_player()
    if shutil.which("npm") is None:
        pytest.skip("npm is not installed")
    aside = tmp_path / "player-aside"
    shutil.move(str(player.PLAYER), aside)
    try:
        assert web.main([str(shot), "-o", str(tmp_path / "site")]) == 0
        assert "building the review player: npm run build" in capsys.readouterr().err
        assert (player.PLAYER / "index.html").is_file()
        assert (tmp_path / "site" / "index.html").read_text() == (player.PLAYER / "index.html").read_text()
    finally:
        if not (player.PLAYER / "index.html").is_file():
            shutil.rmtree(player.PLAYER, ignore_errors=True)
            shutil.move(str(aside), player.PLAYER)
