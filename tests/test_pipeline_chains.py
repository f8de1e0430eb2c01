"""Every entry point is one call into diviseme.pipeline: the same settings give the same bytes."""

from __future__ import annotations

import ast
import csv
import shutil
from pathlib import Path

import pytest
from batch_fixtures import tiny_head
from pxr import Sdf

from diviseme.batch.manifest import read_manifest
from diviseme.batch.runner import run_batch
from diviseme.console import main as diviseme
from diviseme.console.samples import find_samples

LAYERS = ("shot.usda", "shot.anim.usdc")


@pytest.fixture(scope="module")
def samples_root(repo_root):
    root = repo_root / "sample_stages"
    if not (root / "head" / "head.usdc").is_file():
        pytest.skip("the sample head is not built yet (diviseme head -o sample_stages/head/head.usdc)")
    return root


def _flags(settings) -> list[str]:
    """The command-line flags of a sample's settings."""
    h = settings.living_head
    out = ["--method", settings.method, "--fps", str(settings.fps),
           "--start-frame", str(settings.start_frame)]
    if not settings.dynamics:
        out.append("--no-dynamics")
    if not h.enabled:
        return out + ["--no-motion"]
    if h.emotion:
        out += ["--emotion", h.emotion]
    return out + ["--seed", str(h.seed)]


def _same(folder_a: Path, folder_b: Path, names=LAYERS) -> list[str]:
    return [n for n in names if (folder_a / n).read_bytes() != (folder_b / n).read_bytes()]


def _unmade(path: Path) -> str:
    """The layer's text without its provenance (customLayerData)."""
    layer = Sdf.Layer.OpenAsAnonymous(str(path))
    layer.customLayerData = {}
    return layer.ExportToString()


def _same_animation(folder_a: Path, folder_b: Path) -> bool:
    """The animation layers agree but for provenance (the inputs' WAVs differ in rate)."""
    return _unmade(folder_a / "shot.anim.usdc") == _unmade(folder_b / "shot.anim.usdc")


def test_when_generate_gets_a_samples_settings_as_flags_then_its_layers_are_the_committed_ones(
        tmp_path, samples_root):
    (tmp_path / "head").symlink_to(samples_root / "head", target_is_directory=True)
    differ = []
    for sample in find_samples(samples_root):
        out = tmp_path / "shots" / sample.name
        argv = ["generate", str(sample.input), "-o", str(out / "shot.usda"), "-q",
                "--head", str(tmp_path / "head" / "head.usdc"), *_flags(sample.settings)]
        assert diviseme(argv) == 0
        differ += [f"{sample.name}/{n}" for n in _same(out, sample.folder)]
    assert differ == []


def test_when_a_manifest_holds_the_samples_then_batch_writes_the_committed_layers(
        tmp_path, samples_root):
    # a link to the bundled head: the shots reference it by its search-path identifier
    (tmp_path / "head").symlink_to(samples_root / "head", target_is_directory=True)
    samples = find_samples(samples_root)
    manifest = tmp_path / "manifest.csv"
    with open(manifest, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["id", "phonemes", "head", "method", "fps", "start_frame", "motion",
                    "emotion", "seed", "dynamics"])
        for s in samples:
            h = s.settings.living_head
            w.writerow([s.name, s.input, tmp_path / "head" / "head.usdc", s.method,
                        s.settings.fps, s.settings.start_frame, h.enabled, h.emotion or "",
                        h.seed, s.settings.dynamics])
    report = run_batch(read_manifest(manifest), tmp_path / "shots", jobs=1)
    assert report.failed == 0, report.rows
    assert [n for s in samples for n in _same(tmp_path / "shots" / s.name, s.folder)] == []


def test_when_a_row_sets_every_living_head_setting_then_it_equals_the_command_line(
        tmp_path, repo_root, samples_root):
    shutil.copytree(samples_root / "head", tmp_path / "head")  # with blink, brow and neck
    head = tmp_path / "head" / "head.usdc"
    data = repo_root / "plugin" / "data"
    line = repo_root / "sample_stages" / "batch" / "lines" / "hello.json"
    marks = tmp_path / "marks.json"
    marks.write_text('[{"start": 0.1, "end": 0.5, "emotion": "sad", "degree": 0.7}]\n')
    living = {"emotion": "happy:0.4", "emotion_marks": marks, "blinks": "false",
              "brows": "false", "head_motion": "true", "expressiveness": "1.5", "seed": "9",
              "emotion_set": data / "emotions.json", "motion_parameters": data / "motion.json"}
    manifest = tmp_path / "manifest.csv"
    with open(manifest, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["id", "phonemes", "head", "fps", "start_frame", *living])
        w.writerow(["line", line, head, "25", "1", *living.values()])
    report = run_batch(read_manifest(manifest), tmp_path / "batch", jobs=1)
    assert report.failed == 0, report.rows
    argv = ["generate", str(line), "-o", str(tmp_path / "cli" / "line" / "shot.usda"), "-q",
            "--head", str(head), "--fps", "25", "--start-frame", "1",
            "--emotion", "happy:0.4", "--emotion-marks", str(marks), "--no-blinks",
            "--no-brows", "--expressiveness", "1.5", "--seed", "9",
            "--emotion-set", str(data / "emotions.json"),
            "--motion-parameters", str(data / "motion.json")]
    assert diviseme(argv) == 0
    assert _same(tmp_path / "batch" / "line", tmp_path / "cli" / "line") == []
    plain = tmp_path / "plain" / "line" / "shot.usda"  # the settings made a difference
    assert diviseme([*argv[:2], "-o", str(plain), *argv[4:11]]) == 0
    # the animation differs, and both layers' provenance records the other settings
    assert _same(plain.parent, tmp_path / "cli" / "line") == ["shot.usda", "shot.anim.usdc"]


@pytest.mark.slow
def test_when_say_and_a_text_row_speak_one_line_then_their_animation_is_the_same(
        tmp_path, repo_root):
    pytest.importorskip("espeakng_loader")
    head = tiny_head(tmp_path / "head.usda")
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(f"id,text,head,voice,seed\nline,Good morning.,{head},en-gb,3\n")
    report = run_batch(read_manifest(manifest), tmp_path / "batch", jobs=1)
    assert report.failed == 0, report.rows
    assert diviseme(["say", "Good morning.", "--voice", "en-gb", "--seed", "3", "--head",
                     str(head), "-o", str(tmp_path / "cli" / "line" / "shot.usda"), "-q"]) == 0
    assert _same_animation(tmp_path / "batch" / "line", tmp_path / "cli" / "line")


@pytest.mark.slow
def test_when_sync_and_an_audio_row_align_one_take_then_their_animation_is_the_same(
        tmp_path, repo_root):
    pytest.importorskip("pocketsphinx")
    head = tiny_head(tmp_path / "head.usda")
    lines = repo_root / "sample_stages" / "batch" / "lines"
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(f"id,audio,transcript,head\nline,{lines / 'thank_you.wav'},"
                        f"{lines / 'thank_you.txt'},{head}\n")
    report = run_batch(read_manifest(manifest), tmp_path / "batch", jobs=1)
    assert report.failed == 0, report.rows
    shot = tmp_path / "cli" / "line" / "shot.usda"
    assert diviseme(["sync", str(lines / "thank_you.wav"), "--transcript-file",
                     str(lines / "thank_you.txt"), "--head", str(head), "-o", str(shot),
                     "-q"]) == 0
    assert _same_animation(tmp_path / "batch" / "line", shot.parent)


def _imports(path: Path, package: str) -> set[str]:
    """Absolute names of the diviseme modules a file imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n for n in names if n.startswith("diviseme")}


def test_no_module_outside_console_imports_from_console(repo_root):
    offenders = []
    for folder, package in (("plugin", "diviseme"), ("render", "diviseme.render")):
        for path in sorted((repo_root / folder).rglob("*.py")):
            rel = path.relative_to(repo_root / folder)
            if folder == "plugin" and rel.parts[0] in ("console", "__main__.py"):
                continue
            pkg = ".".join([package, *rel.parts[:-1]])
            if any(n == "diviseme.console" or n.startswith("diviseme.console.")
                   for n in _imports(path, pkg)):
                offenders.append(str(rel))
    assert offenders == []


def test_when_the_batch_copies_a_recording_then_the_shot_plays_its_own_copy(tmp_path, repo_root):
    head = tiny_head(tmp_path / "head.usda")
    lines = repo_root / "sample_stages" / "batch" / "lines"
    line = tmp_path / "line.json"
    shutil.copy(lines / "hello.json", line)
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(f"id,phonemes,audio,head\nline,{line},{lines / 'thank_you.wav'},{head}\n")
    report = run_batch(read_manifest(manifest), tmp_path / "out", jobs=1)
    assert report.failed == 0, report.rows
    assert (tmp_path / "out" / "line" / "audio.wav").is_file()
    assert "@./audio.wav@" in (tmp_path / "out" / "line" / "shot.usda").read_text()


def test_when_the_rate_is_50_over_3_then_the_speech_data_reads_it_back_exactly(tmp_path,
                                                                                repo_root):
    from fractions import Fraction

    from pxr import Usd

    from diviseme.usd.schema import read_speech, stage_frame_rate

    head = tiny_head(tmp_path / "head.usda")
    line = repo_root / "sample_stages" / "batch" / "lines" / "hello.json"
    shot = tmp_path / "shot.usda"
    assert diviseme(["generate", str(line), "--fps", "50/3", "--head", str(head), "-o",
                     str(shot), "-q"]) == 0
    stage = Usd.Stage.Open(str(shot))
    speech = read_speech(stage.GetPrimAtPath("/World/Head/Skel/SpeechAnim"))
    assert speech.fps_ratio == Fraction(50, 3) and speech.frame_rate == Fraction(50, 3)
    assert stage_frame_rate(stage) == Fraction(50, 3)
    assert "int2 diviseme:speech:framesPerSecondRatio = (50, 3)" in \
        Sdf.Layer.OpenAsAnonymous(str(tmp_path / "shot.anim.usdc")).ExportToString()


@pytest.mark.slow
def test_when_fps_is_50_over_3_then_the_exr_metadata_says_50_over_3_from_one_opened_stage(tmp_path, repo_root,
                                                                     monkeypatch):
    pytest.importorskip("mitsuba")
    from usd_test_heads import au_head

    from diviseme.render import exr, scene

    opened = []
    real_open = scene.open_usd
    monkeypatch.setattr(scene, "open_usd", lambda path: opened.append(path) or real_open(path))

    head = au_head(tmp_path / "head.usda")
    line = repo_root / "sample_stages" / "batch" / "lines" / "hello.json"
    shot = tmp_path / "line" / "shot.usda"
    assert diviseme(["generate", str(line), "--fps", "50/3", "--head", str(head), "-o",
                     str(shot), "-q"]) == 0
    out = tmp_path / "renders"
    assert diviseme(["render", str(shot), "-o", str(out), "--frames", "1002",
                     "--resolution", "32x24", "--spp", "1", "-q"]) == 0
    header = exr.read_header(out / "line.1002.exr")
    assert tuple(int(v) for v in header["framesPerSecond"]) == (50, 3)
    assert header["fps"] == "50/3"
    assert len(opened) == 1  # the stage is opened once a render


@pytest.mark.slow
def test_the_python_example_of_the_pipeline_guide_runs_as_written(tmp_path, repo_root,
                                                                   monkeypatch):
    pytest.importorskip("mitsuba")
    import re

    doc = (repo_root / "docs" / "pipeline-api.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", doc, re.S).group(1)
    monkeypatch.chdir(repo_root)
    lines = []
    exec(code.replace("out/api", str(tmp_path)), {"print": lambda *a: lines.append(a)})
    assert lines[-1] == (["affluence.1001.exr", "affluence.1002.exr"],)
    shot, first, last = next(a for a in lines if len(a) == 3)
    assert first == 1001 and last > 1001 and str(shot).startswith(str(tmp_path))
