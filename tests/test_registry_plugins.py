"""The plugin registry: readers, exporters and alphabets from manifests and entry points."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from diviseme.console import main as diviseme
from diviseme.errors import InputError
from diviseme.registry import ENV, build_registry

GUIDE = Path(__file__).resolve().parent.parent / "docs" / "add-a-format.md"


def _guide_blocks(kind: str) -> list[str]:
    """The ``kind`` code blocks of docs/add-a-format.md, in order: the test installs them."""
    return re.findall(rf"```{kind}\n(.*?)```", GUIDE.read_text(encoding="utf-8"), re.S)


CUES = "_ 0.0 0.2\np 0.2 0.3\nA: 0.3 0.6\nm 0.6 0.7\n_ 0.7 1.0\n"


@pytest.fixture
def studio_package(tmp_path):
    """An installed distribution (dist-info with an entry point) and its package, in tmp_path."""
    reader, exporter = _guide_blocks("python")
    manifest = json.loads(_guide_blocks("json")[0])
    package = tmp_path / "site" / "studio_lipsync"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text('"""Studio formats for diviseme."""\n')
    (package / "cues.py").write_text(reader)
    (package / "tsv.py").write_text(exporter)
    (package / "plugin_manifest.json").write_text(json.dumps(manifest))
    points = tomllib.loads(_guide_blocks("toml")[0])["project"]["entry-points"]
    entry = "\n".join(f"{k} = {v}" for k, v in points["diviseme.plugins"].items())
    info = tmp_path / "site" / "studio_lipsync-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: studio-lipsync\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[diviseme.plugins]\n{entry}\n")
    return tmp_path / "site"


def _run(site, *argv, cwd):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    env.pop(ENV, None)
    return subprocess.run([sys.executable, "-m", "diviseme", *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_when_a_package_registers_a_reader_and_an_exporter_then_tracks_uses_both(
        studio_package, tmp_path):
    (tmp_path / "line.cue").write_text(CUES)
    done = _run(studio_package, "tracks", "line.cue", "-o", "line.tsv", "--start-frame", "1",
                cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    rows = (tmp_path / "line.tsv").read_text().splitlines()
    from diviseme.database import default_database

    assert rows[0].split("\t") == ["frame", *default_database().au_names]
    assert [r.split("\t")[0] for r in rows[1:]] == [str(f) for f in range(1, 26)]
    first, last = rows[1].split("\t")[1:], rows[-1].split("\t")[1:]
    assert all(float(w) == 0.0 for w in first + last)  # rest at both ends
    assert max(float(w) for r in rows[1:] for w in r.split("\t")[1:]) > 0.5  # /A:/ opens


def test_when_a_package_registers_formats_then_plugins_lists_them_with_their_origin(
        studio_package, tmp_path):
    done = _run(studio_package, "plugins", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    cues = next(line for line in done.stdout.splitlines() if line.strip().startswith("cues"))
    assert ".cue" in cues and "entry point studio (studio_lipsync)" in cues


def _manifest(path, **kinds):
    path.write_text(json.dumps({"schema": "diviseme.PluginManifest.1", **kinds}))
    return str(path)


def test_when_two_manifests_name_one_exporter_then_the_first_wins_and_the_other_is_reported(
        tmp_path):
    env = _manifest(tmp_path / "m.json", exporters=[
        {"name": "csv", "module": "studio.csv", "suffixes": [".csv"]}])
    reg = build_registry(env=env, entry_points=[])
    assert reg.get("exporters", "csv").module == "studio.csv"
    assert reg.get("exporters", "json").module == "diviseme.exporters.json_tracks"
    assert any("'csv' is already registered by" in p and "first one is used" in p
               for p in reg.problems)


def test_when_a_plugin_fails_to_load_then_it_is_reported_and_skipped(tmp_path):
    broken = EntryPoint("broken", "no_such_studio_package", "diviseme.plugins")
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{not json")
    env = os.pathsep.join([str(bad_json), _manifest(tmp_path / "m.json", readers=[
        {"name": "ghost", "module": "no_such_module.ghost", "suffixes": [".ghost"]}])])
    reg = build_registry(env=env, entry_points=[broken])
    assert any("entry point broken" in p and "ModuleNotFoundError" in p for p in reg.problems)
    assert any(str(bad_json) in p and "cannot read the plugin manifest" in p for p in reg.problems)
    assert "pho" in reg.names("readers")  # the built-ins still work
    with pytest.raises(InputError, match="the reader 'ghost' cannot be loaded: ModuleNotFoundError"):
        reg.get("readers", "ghost").load()


def test_when_a_manifest_has_another_schema_then_it_is_skipped_naming_the_version(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"schema": "diviseme.PluginManifest.7", "readers": []}))
    reg = build_registry(env=str(path), entry_points=[])
    assert any("this version reads diviseme.PluginManifest.1" in p for p in reg.problems)


def test_when_plugins_finds_a_broken_manifest_then_it_says_so_and_exits_1(tmp_path, monkeypatch,
                                                                          capsys):
    from diviseme import registry

    bad = tmp_path / "bad.json"
    bad.write_text("[]")
    monkeypatch.setenv(ENV, str(bad))
    registry.registry.cache_clear()
    try:
        assert diviseme(["plugins"]) == 1
    finally:
        monkeypatch.delenv(ENV)
        registry.registry.cache_clear()
    assert "a plugin manifest is a JSON object; skipped" in capsys.readouterr().err


def test_the_docs_format_table_is_the_registrys(repo_root):
    from diviseme.console.plugins import markdown_table

    assert markdown_table("readers") in (repo_root / "docs" / "input-formats.md").read_text()


def test_every_built_in_reader_names_itself_as_its_manifest_does_and_sniffs_shared_suffixes():
    from diviseme.registry import registry

    reg = registry()
    for entry in reg.all("readers"):
        assert entry.load().NAME == entry.name
        if any(len(reg.by_suffix("readers", s)) > 1 for s in entry.suffixes):
            assert callable(entry.load().looks_like), entry.name


def test_when_a_manifest_registers_an_alphabet_then_readers_map_and_detect_it(tmp_path):
    tables = tmp_path / "tables"
    tables.mkdir()
    (tables / "studio.json").write_text(json.dumps({
        "schema": "diviseme.Alphabet.1", "name": "studio", "title": "studio phones",
        "pauses": ["SIL"], "map": {"PEE": "p", "AAH": "A:", "EMM": "m", "OOH": "u:"}}))
    manifest = _manifest(tmp_path / "m.json", alphabets=[{"name": "studio",
                                                          "table": "tables/studio.json"}])
    (tmp_path / "line.pho").write_text("SIL 200\nPEE 80\nAAH 250\nEMM 90\nOOH 200\nSIL 200\n")
    env = dict(os.environ, **{ENV: manifest})
    done = subprocess.run([sys.executable, "-m", "diviseme", "tracks", "line.pho", "-o",
                           "line.json"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "alphabet: detected studio (studio knows 4 of 4 phone labels" in done.stderr
    phonemes = json.loads((tmp_path / "line.json").read_text())["phonemes"]
    assert [p["symbol"] for p in phonemes] == ["_", "p", "A:", "m", "u:", "_"]
