"""`diviseme validate` and `diviseme env` from the command line."""

from __future__ import annotations

import json
import math

from pxr import Vt
from usd_test_stages import clean_stage, prim

from diviseme.console import main


def _write(tmp_path, name="head.usda", broken=False):
    stage = clean_stage()
    if broken:
        attr = prim(stage, "/Head/Speech").GetAttribute("blendShapeWeights")
        row = list(attr.Get(1004))
        row[0] = math.nan
        attr.Set(Vt.FloatArray(row), 1004)
        stage.SetTimeCodesPerSecond(25)
    path = tmp_path / name
    stage.GetRootLayer().Export(str(path))
    return path


def test_when_the_stage_is_clean_then_validate_exits_0(tmp_path, capsys):
    assert main(["validate", str(_write(tmp_path))]) == 0
    out, err = capsys.readouterr()
    assert out == "" and "0 error(s), 0 warning(s) in 1 stage(s)" in err


def test_when_the_stage_is_broken_then_each_finding_is_printed_with_its_prim(tmp_path, capsys):
    assert main(["validate", str(_write(tmp_path, broken=True))]) == 1
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert any(line.startswith("error: /Head/Speech: 1 weights are not finite")
               and "[diviseme:WeightsInRange.NotFinite]" in line for line in lines)
    assert any("[diviseme:SpeechTiming.TimeCodesPerSecond]" in line for line in lines)
    assert "2 error(s)" in err


def test_json_output_is_one_object_with_the_findings(tmp_path, capsys):
    path = _write(tmp_path, broken=True)
    assert main(["validate", "--json", str(path)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is False and report["errors"] == 2 and report["warnings"] == 0
    codes = {(f["validator"], f["code"], f["path"]) for f in report["findings"]}
    assert codes == {("diviseme:WeightsInRange", "NotFinite", "/Head/Speech"),
                     ("diviseme:SpeechTiming", "TimeCodesPerSecond", "/Head/Speech")}
    assert all(f["stage"] == str(path) and f["severity"] == "error" for f in report["findings"])


def test_when_a_stage_cannot_be_opened_then_one_line_and_the_others_are_still_checked(
        tmp_path, capsys):
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef Xform \"A\" {\n  double x = [\n}\n", encoding="utf-8")
    good = _write(tmp_path)
    assert main(["validate", str(bad), str(tmp_path / "none.usda"), str(good)]) == 1
    out, err = capsys.readouterr()
    errors = [line for line in err.splitlines() if ": error: " in line]
    assert len(errors) == 2
    assert errors[0].startswith(f"diviseme validate: error: {bad}: cannot open as a USD stage")
    assert "none.usda: no such file" in errors[1]
    assert "Traceback" not in err and out == ""
    assert "in 1 stage(s); 2 could not be opened" in err


def test_env_prints_the_export_line_and_json(capsys):
    from diviseme.usd.placement import sample_head_folder
    from diviseme.usd.registration import schema_dir

    assert main(["env"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines == [f"export PXR_PLUGINPATH_NAME={schema_dir()}"
                     "${PXR_PLUGINPATH_NAME:+:$PXR_PLUGINPATH_NAME}",
                     f"export PXR_AR_DEFAULT_SEARCH_PATH={sample_head_folder()}"
                     "${PXR_AR_DEFAULT_SEARCH_PATH:+:$PXR_AR_DEFAULT_SEARCH_PATH}"]
    assert main(["env", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["schema_dir"] == str(schema_dir()) and info["registered"] is True
    assert (schema_dir() / "plugInfo.json").is_file()


def test_the_export_line_works_in_a_posix_shell(tmp_path):
    import subprocess

    from diviseme.console.env import export_line
    from diviseme.usd.registration import schema_dir

    script = f'PXR_PLUGINPATH_NAME=/other; {export_line(str(schema_dir()))}; ' \
             'printf %s "$PXR_PLUGINPATH_NAME"'
    done = subprocess.run(["sh", "-c", script], capture_output=True, text=True, timeout=30)
    assert done.stdout == f"{schema_dir()}:/other"
