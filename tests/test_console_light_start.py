"""The command starts light: USD loads only when a stage is read, and is then ready for diviseme."""

from __future__ import annotations

import json
import subprocess
import sys

_LOADED = "import sys, json; {code}; print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('pxr', 'scipy', 'pocketsphinx'))))"


def _modules(code: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", _LOADED.format(code=code)], capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_when_diviseme_is_imported_then_usd_is_not_loaded():
    assert _modules("import diviseme") == []


def test_when_the_command_list_is_printed_then_no_command_module_or_usd_is_imported():
    code = ("import diviseme.console as c; c.main(['--help']); "
            "sys.stderr.write(str([m for m in c.COMMANDS.values() if 'diviseme.console.' + m in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", _LOADED.format(code=code)], capture_output=True,
                          text=True, check=True)
    lines = done.stdout.strip().splitlines()
    assert json.loads(lines[-1]) == []
    assert done.stderr.strip() == "[]"
    # the summaries are still each command's docstring line
    import diviseme.console.sync as sync

    assert f"  sync       {sync.__doc__.strip().splitlines()[0]}" in lines


def test_when_usd_is_imported_after_diviseme_then_the_schema_and_the_bundled_head_resolve():
    code = ("import diviseme; from pxr import Usd, Ar; "
            "print(Usd.SchemaRegistry().FindConcretePrimDefinition('DivisemeDatabase') is not None); "
            "print(bool(str(Ar.GetResolver().Resolve('diviseme_sample_head.usda'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True", "True"]


def test_when_usd_was_imported_before_diviseme_then_the_schema_is_registered_at_once():
    code = ("from pxr import Usd; import diviseme; "
            "print(Usd.SchemaRegistry().FindConcretePrimDefinition('DivisemeDatabase') is not None)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True"]


def test_when_a_diviseme_module_is_the_first_to_import_usd_then_it_is_ready_too():
    code = ("import diviseme.usd.placement as p; from pxr import Usd; "
            "print(Usd.SchemaRegistry().FindConcretePrimDefinition('DivisemeDatabase') is not None, "
            "p.WORLD)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True", "/World"]


def test_when_usd_loads_inside_a_command_then_its_warnings_are_still_held_back(tmp_path):
    """The diagnostics trap is set as pxr loads mid-command: USD's own warning is folded
    into one line, not printed by USD."""
    code = ("import diviseme.console.common as c, argparse\n"
            "def body(args):\n"
            "    from pxr import Tf\n"
            "    Tf.Warn('a warning from USD')\n"
            "    return 0\n"
            "print(c.run('check', body, argparse.Namespace(debug=False)))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["0"]
    assert done.stderr.strip().splitlines() == [
        "diviseme check: USD reported 1 warning, the first: a warning from USD "
        "(--debug shows them all)"]


def test_when_a_short_line_of_a_checked_head_is_synced_then_numpy_ma_is_not_loaded(tmp_path):
    """numpy's median and unique load numpy.ma (some 15 ms of the line's start-up); the head's
    checks may, the first time (usd/head_facts.py keeps that they passed)."""
    from pathlib import Path

    wav = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "audio" / "arctic_a0009.wav"
    if not wav.is_file():
        import pytest

        pytest.skip(f"{wav} absent (../shared/data/SOURCES.md)")
    code = ("from diviseme.console import main; "
            f"code = main(['sync', {str(wav)!r}, '--transcript', "
            "'He turned sharply, and faced Gregson across the table.', "
            f"'-o', {str(tmp_path / 'shot.usda')!r}, '-q']); "
            "print(code, 'numpy.ma' in sys.modules)")
    for _ in range(2):  # the first run checks the head and keeps that it passed
        done = subprocess.run([sys.executable, "-c", "import sys; " + code], capture_output=True,
                              text=True, check=True)
    assert done.stdout.split() == ["0", "False"]
    assert (tmp_path / "shot.anim.usdc").is_file()
