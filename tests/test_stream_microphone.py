"""`diviseme stream --microphone`: a device that does not exist is refused naming the devices
that do, through the real PortAudio (this machine may have none)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from diviseme.errors import InputError


def _devices():
    from diviseme.stream.microphone import input_devices

    try:
        return input_devices()
    except InputError as exc:  # no sounddevice or no PortAudio here: what the command says
        pytest.skip(exc.message)


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "diviseme", "stream", *args], capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)


def test_when_a_device_does_not_exist_then_the_devices_that_do_are_named():
    devices = _devices()
    run = _run("--microphone", "--device", "no such microphone 42")
    assert run.returncode == 1 and run.stdout == ""
    line = run.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    listing = ("PortAudio finds no input device on this machine" if not devices else
               "the input devices are " + "; ".join(f"{i}: {n}" for i, n in devices))
    assert line == ("diviseme stream: error: --device: no input device is named "
                    f"'no such microphone 42': {listing}")


def test_when_the_devices_are_listed_then_each_input_is_a_line():
    devices = _devices()
    run = _run("--list-devices")
    assert run.returncode == 0
    assert run.stdout == "".join(f"{i}\t{n}\n" for i, n in devices)
    if not devices:
        assert run.stderr.strip() == "no input device: PortAudio finds none on this machine"


def test_when_there_is_no_default_input_then_the_microphone_is_refused_before_any_output():
    from diviseme.stream.microphone import pick_device

    devices = _devices()
    import sounddevice

    if devices and sounddevice.default.device[0] is not None and sounddevice.default.device[0] >= 0:
        pytest.skip("this machine has a default input device")
    run = _run("--microphone")
    assert run.returncode == 1 and run.stdout == ""
    assert run.stderr.startswith("diviseme stream: error: --microphone: there is no default "
                                 "input device: ")
    with pytest.raises(InputError, match="no default input device"):
        pick_device(None)


def test_when_device_is_given_without_microphone_then_it_is_a_usage_error():
    run = _run("--device", "1")
    assert run.returncode != 0 and run.stderr.strip() == "diviseme stream: error: --device is for --microphone"
