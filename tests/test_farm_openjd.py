"""diviseme farm openjd: a job template that OpenJD accepts and whose local run matches a batch."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from batch_fixtures import phoneme_manifest, tiny_head, tree

from diviseme.batch.manifest import read_manifest
from diviseme.batch.openjd import MAX_RANGE, chunks, frame_text, job_template
from diviseme.batch.row import Options, frame_range
from diviseme.batch.runner import run_batch
from diviseme.console import main as cli
from diviseme.render.movie import probe, timecode

BIN = Path(sys.executable).parent
OPENJD = shutil.which("openjd", path=str(BIN)) or shutil.which("openjd")
DIVISEME = shutil.which("diviseme", path=str(BIN))
needs_openjd = pytest.mark.skipif(OPENJD is None or DIVISEME is None,
                                  reason="openjd-cli or the diviseme command is not installed")


@pytest.fixture(scope="module")
def head(tmp_path_factory):
    return tiny_head(tmp_path_factory.mktemp("head") / "head.usda")


def _openjd(*args) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    return subprocess.run([OPENJD, *map(str, args)], capture_output=True, text=True, env=env,
                          timeout=300)


def test_when_frames_are_chunked_then_farm_syntax_is_compact():
    assert frame_text([1001]) == "1001"
    assert frame_text(list(range(1001, 1025))) == "1001-1024"
    assert frame_text(list(range(1001, 1048, 2))) == "1001-1047x2"
    assert frame_text([1, 2, 5]) == "1-2,5"
    assert chunks(list(range(1001, 1026)), 10) == ["1001-1010", "1011-1020", "1021-1025"]


def test_when_render_is_asked_then_steps_chain_and_tasks_pair_shots_with_chunks(tmp_path, head):
    manifest = read_manifest(phoneme_manifest(tmp_path, 2, seconds=(1.0, 1.0), head=head))
    template = job_template(manifest, tmp_path / "job.yaml", tmp_path / "out", render=True, chunk=10)
    steps = {s["name"]: s for s in template["steps"]}
    assert list(steps) == ["generate", "render", "assemble"]
    assert steps["render"]["dependencies"] == [{"dependsOn": "generate"}]
    assert steps["assemble"]["dependencies"] == [{"dependsOn": "render"}]
    space = steps["render"]["parameterSpace"]
    shots, frames = (d["range"] for d in space["taskParameterDefinitions"])
    assert space["combination"] == "(Shot, Frames)"
    expected = []
    for row in manifest.rows:  # each row's own range, as the batch will make it
        first, last = frame_range(row)
        expected += [(row.id, c) for c in chunks(list(range(first, last + 1)), 10)]
    assert list(zip(shots, frames)) == expected
    args = steps["render"]["script"]["actions"]["onRun"]["args"]
    assert args[:2] == ["render", "{{Param.OutDir}}/{{Task.Param.Shot}}/shot.usda"]
    assert args[4:6] == ["--frames", "{{Task.Param.Frames}}"]
    params = {p["name"]: p for p in template["parameterDefinitions"]}
    assert params["OutDir"]["default"] == "out" and params["Manifest"]["default"] == "manifest.csv"


def test_when_tasks_exceed_openjd_limits_then_render_steps_are_split(tmp_path, head):
    manifest = read_manifest(phoneme_manifest(tmp_path, 3, seconds=(15.0, 16.0), head=head))
    template = job_template(manifest, tmp_path / "job.yaml", tmp_path / "out", render=True,
                            chunk=1)
    names = [s["name"] for s in template["steps"]]
    assert names[0] == "generate" and names[-1] == "assemble"
    renders = [s for s in template["steps"] if s["name"].startswith("render")]
    sizes = [len(s["parameterSpace"]["taskParameterDefinitions"][0]["range"]) for s in renders]
    total = sum(last - first + 1 for first, last in map(frame_range, manifest.rows))
    assert total > MAX_RANGE and sum(sizes) == total and max(sizes) <= MAX_RANGE
    assert len(renders) == 2
    assert template["steps"][-1]["dependencies"] == [{"dependsOn": s["name"]} for s in renders]


@needs_openjd
def test_when_template_is_written_then_openjd_check_accepts_it(tmp_path, head):
    manifest = phoneme_manifest(tmp_path, 3, head=head)
    out = tmp_path / "job.template.yaml"
    assert cli(["farm", "openjd", str(manifest), "-o", str(out), "--render", "--chunk", "4"]) == 0
    assert yaml.safe_load(out.read_text())["specificationVersion"] == "jobtemplate-2023-09"
    checked = _openjd("check", out)
    assert checked.returncode == 0, checked.stdout + checked.stderr


@needs_openjd
def test_when_generate_step_runs_in_openjd_then_outputs_equal_the_batch(tmp_path, head):
    folder = tmp_path / "job"
    manifest = phoneme_manifest(folder, 3, head=head)
    template = folder / "job.template.yaml"
    assert cli(["farm", "openjd", str(manifest), "-o", str(template), "--outdir",
                str(folder / "farm" / "out")]) == 0
    done = _openjd("run", template, "--step", "generate", "-p", f"Diviseme={DIVISEME}")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert run_batch(read_manifest(manifest), folder / "batch" / "out", jobs=1).failed == 0
    farm, batch = tree(folder / "farm" / "out"), tree(folder / "batch" / "out")
    assert farm == batch and len(farm) == 9


@needs_openjd
@pytest.mark.slow
def test_when_whole_job_runs_in_openjd_then_frames_and_movie_equal_the_batch(tmp_path, head):
    """Generate, a 2-frame render in 1-frame chunks at 32x24, 1 spp, and the review movie."""
    folder = tmp_path / "job"
    manifest = phoneme_manifest(folder, 1, head=head)
    template = folder / "job.template.yaml"
    render = ["--frames", "1001-1002", "--resolution", "32x24", "--spp", "1"]
    assert cli(["farm", "openjd", str(manifest), "-o", str(template), "--render", "--chunk", "1",
                "--outdir", str(folder / "farm" / "out"), *render]) == 0
    done = _openjd("run", template, "--step", "assemble", "--run-dependencies",
                   "-p", f"Diviseme={DIVISEME}")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    options = Options(render=True, frames="1001-1002", resolution="32x24", spp=1)
    assert run_batch(read_manifest(manifest), folder / "batch" / "out", options, jobs=1).failed == 0
    farm = tree(folder / "farm" / "out" / "line_0000", skip=("row.json",))
    batch = tree(folder / "batch" / "out" / "line_0000", skip=("row.json",))
    assert sorted(farm) == sorted(batch)
    assert [n for n in farm if n.startswith("renders/")] == [
        n for n in farm if n.startswith("renders/") and n.endswith((".1001.exr", ".1002.exr"))]
    assert len([n for n in farm if n.startswith("renders/")]) == 2
    movies = [n for n in farm if n.startswith("review/") and n.endswith(".mp4")]
    assert len(movies) == 1
    info = probe(folder / "farm/out/line_0000" / movies[0])
    assert info.frames == 2 and info.timecode == timecode(1001, info.fps)
    assert info.audio_seconds is None or info.audio_seconds == pytest.approx(2 / info.fps,
                                                                             abs=1e-3)
    for name in farm:
        if name.endswith(".exr"):
            _same_frame(folder / "farm/out/line_0000" / name, folder / "batch/out/line_0000" / name)
        elif name.startswith("review/"):
            continue  # made from the beauty pass, which _same_frame allows to differ in noise
        else:
            assert farm[name] == batch[name], name


def _same_frame(a_path, b_path):
    """The same channels, each with the same mean within 10 % (or 0.01).

    EXR headers carry render timings, so bytes differ. A frame rendered first in a process
    (the farm's one-chunk tasks) and the same frame rendered after others (the batch) run
    through different Dr.Jit kernels, and at 1 spp the float differences between them move
    single samples (seen: about half the beauty pixels differ, alpha and AOV edges too), so
    frames are compared by channel means, not pixel by pixel.
    """
    import OpenImageIO as oiio

    a, b = oiio.ImageBuf(str(a_path)), oiio.ImageBuf(str(b_path))
    names = list(a.spec().channelnames)
    assert names == list(b.spec().channelnames)
    pa, pb = a.get_pixels(), b.get_pixels()
    assert pa.shape == pb.shape
    for i, name in enumerate(names):
        ma, mb = float(abs(pa[..., i]).mean()), float(abs(pb[..., i]).mean())
        assert abs(ma - mb) <= max(0.1 * max(ma, mb), 0.01), (a_path.name, name, ma, mb)


def test_when_the_rows_are_published_then_the_template_takes_their_ranges_from_the_records(
        tmp_path, head, monkeypatch):
    from diviseme.batch import openjd
    from diviseme.batch.runner import run_batch

    manifest = read_manifest(phoneme_manifest(tmp_path, 2, seconds=(1.0, 1.5), head=head))
    out = tmp_path / "out"
    assert run_batch(manifest, out, jobs=1).failed == 0
    expected = [frame_range(row) for row in manifest.rows]

    def no_source(row):  # the records alone must do
        raise AssertionError(f"read the source of {row.id}")

    monkeypatch.setattr(openjd, "frame_range", no_source)
    template = job_template(manifest, tmp_path / "job.yaml", out, render=True, chunk=1000)
    render = next(s for s in template["steps"] if s["name"] == "render")
    frames = render["parameterSpace"]["taskParameterDefinitions"][1]["range"]
    assert frames == [f"{a}-{b}" for a, b in expected]
    (out / manifest.rows[0].id / "row.json").write_text("{}")  # no longer current
    with pytest.raises(AssertionError, match="read the source of"):
        job_template(manifest, tmp_path / "job.yaml", out, render=True, chunk=1000)


def test_when_frames_are_given_then_they_are_a_job_parameter_expanded_by_openjd(tmp_path, head):
    manifest = read_manifest(phoneme_manifest(tmp_path, 2, seconds=(1.0, 1.0), head=head))
    template = job_template(manifest, tmp_path / "job.yaml", tmp_path / "out", render=True,
                            frames="1001-1009x2", resolution="64x48", spp=4)
    params = {p["name"]: p for p in template["parameterDefinitions"]}
    assert params["Frames"]["default"] == "1001-1009:2"  # OpenJD's step syntax
    assert (params["Resolution"]["default"], params["Spp"]["default"]) == ("64x48", 4)
    assert params["Resolution"]["userInterface"]["control"] == "LINE_EDIT"
    assert params["Spp"]["userInterface"]["control"] == "SPIN_BOX"
    assert params["OutDir"]["userInterface"]["control"] == "CHOOSE_DIRECTORY"
    assert params["Manifest"]["userInterface"]["control"] == "CHOOSE_INPUT_FILE"
    (render,) = [s for s in template["steps"] if s["name"] == "render"]
    space = render["parameterSpace"]
    assert space["combination"] == "Shot * Frame"
    assert space["taskParameterDefinitions"][1] == {"name": "Frame", "type": "INT",
                                                    "range": "{{Param.Frames}}"}
    args = render["script"]["actions"]["onRun"]["args"]
    assert args[4:] == ["--frames", "{{Task.Param.Frame}}", "--quiet", "--resolution",
                        "{{Param.Resolution}}", "--quality", "{{Param.Quality}}", "--spp",
                        "{{Param.Spp}}"]
    assert params["Quality"]["allowedValues"] == ["none", "draft", "review", "final"]
    assert params["Quality"]["default"] == "none"  # as diviseme render --quality none
    assert params["Quality"]["userInterface"]["control"] == "DROPDOWN_LIST"


def test_when_a_quality_is_given_then_spp_is_left_to_the_preset(tmp_path, head):
    manifest = read_manifest(phoneme_manifest(tmp_path, 1, seconds=(1.0, 1.0), head=head))
    template = job_template(manifest, tmp_path / "job.yaml", tmp_path / "out", render=True,
                            quality="review")
    params = {p["name"]: p for p in template["parameterDefinitions"]}
    assert (params["Quality"]["default"], params["Spp"]["default"]) == ("review", 0)
    assert params["Spp"]["minValue"] == 0


def test_when_frames_fall_outside_a_shot_then_the_template_is_refused_naming_it(
        tmp_path, head, capsys):
    manifest = phoneme_manifest(tmp_path, 1, seconds=(0.5, 0.5), head=head)
    first, last = frame_range(read_manifest(manifest).rows[0])
    out = tmp_path / "job.yaml"
    assert cli(["farm", "openjd", str(manifest), "-o", str(out), "--render",
                "--frames", f"{first}-{last + 3}"]) == 1
    err = capsys.readouterr().err
    assert f"shot line_0000 runs {first}-{last}" in err and "3 of the frames" in err
    assert not out.exists()


@needs_openjd
@pytest.mark.slow
def test_when_a_bundle_runs_with_overridden_parameters_then_the_frames_follow_them(
        tmp_path, head):
    """openjd check on the bundle's template, then a run with Frames, Resolution, Quality,
    Spp and OutDir given at submission, not as written: the draft preset with Spp 0 renders
    at the preset's 4 spp, denoised, although the template was written for 16 spp."""
    folder = tmp_path / "job"
    manifest = phoneme_manifest(folder, 1, head=head)
    bundle = tmp_path / "bundle"
    assert cli(["farm", "openjd", str(manifest), "--bundle", str(bundle), "--render",
                "--frames", "1001-1004", "--resolution", "640x480", "--spp", "16",
                "--outdir", str(folder / "written")]) == 0
    assert sorted(p.name for p in bundle.iterdir()) == [
        "asset_references.yaml", "parameter_values.yaml", "template.yaml"]
    values = {v["name"]: v["value"] for v in
              yaml.safe_load((bundle / "parameter_values.yaml").read_text())["parameterValues"]}
    assert values == {"Manifest": str(manifest.resolve()), "OutDir": str(folder / "written")}
    refs = yaml.safe_load((bundle / "asset_references.yaml").read_text())["assetReferences"]
    assert str(manifest.resolve()) in refs["inputs"]["filenames"]
    assert str(head.resolve()) in refs["inputs"]["filenames"]
    assert refs["outputs"]["directories"] == [str(folder / "written")]
    checked = _openjd("check", bundle / "template.yaml")
    assert checked.returncode == 0, checked.stdout + checked.stderr
    out = folder / "overridden"
    done = _openjd("run", bundle / "template.yaml", "--step", "render", "--run-dependencies",
                   "-p", f"Diviseme={DIVISEME}", "-p", f"Manifest={manifest.resolve()}",
                   "-p", f"OutDir={out}", "-p", "Frames=1002-1003", "-p", "Resolution=32x24",
                   "-p", "Quality=draft", "-p", "Spp=0")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    renders = sorted((out / "line_0000" / "renders").glob("*.exr"))
    assert [p.name.split(".")[-2] for p in renders] == ["1002", "1003"]
    from diviseme.render.exr import read_header

    header = read_header(renders[0])
    lo, hi = header["dataWindow"]
    assert (hi[0] - lo[0] + 1, hi[1] - lo[1] + 1) == (32, 24)
    assert header["spp"] == 4 and header["denoised"] == 1
    assert not (folder / "written").exists()
