"""An input device as live audio through sounddevice (PortAudio): 16 kHz 16-bit mono blocks of 20 ms.

A device that does not exist, or a machine with no input at all, is refused naming the input
devices PortAudio finds (or saying there are none), before anything is recorded.
"""

from __future__ import annotations

from ..errors import InputError

#: what the decoder takes (stream.audio_in.RATES) and the block the microphone gives
RATE = 16000
BLOCK_S = 0.02

__all__ = ["BLOCK_S", "RATE", "blocks", "input_devices", "pick_device"]


def _sounddevice():
    try:
        import sounddevice
    except ImportError:
        raise InputError("the microphone needs sounddevice: pip install sounddevice",
                         "--microphone") from None
    except OSError:  # the package is there, the PortAudio library is not
        raise InputError("the microphone needs the PortAudio library (Debian and Ubuntu: "
                         "apt-get install libportaudio2)", "--microphone") from None
    return sounddevice


def input_devices() -> list[tuple[int, str]]:
    """(index, name) of every device with an input channel."""
    sd = _sounddevice()
    return [(int(d["index"]), str(d["name"])) for d in sd.query_devices()
            if int(d["max_input_channels"]) > 0]


def _listing(devices: list[tuple[int, str]]) -> str:
    if not devices:
        return "PortAudio finds no input device on this machine"
    return "the input devices are " + "; ".join(f"{i}: {name}" for i, name in devices)


def pick_device(device: str | None) -> int:
    """The index of ``device`` (an index or a part of a name; None: the default input)."""
    sd = _sounddevice()
    devices = input_devices()
    if device is None:
        default = sd.default.device[0]
        if default is None or int(default) < 0 or int(default) not in dict(devices):
            raise InputError(f"there is no default input device: {_listing(devices)}",
                             "--microphone")
        return int(default)
    if device.strip().isdigit() and int(device) in dict(devices):
        return int(device)
    named = [i for i, name in devices if device.lower() in name.lower()]
    if len(named) == 1:
        return named[0]
    what = "more than one input device is named" if named else "no input device is named"
    raise InputError(f"{what} {device!r}: {_listing(devices)}", "--device")


def blocks(index: int):
    """Blocks of 20 ms of the device's sound, 16 kHz int16 mono PCM bytes, as they are heard,
    until the generator is closed."""
    import queue

    sd = _sounddevice()
    heard: queue.Queue = queue.Queue()
    frames = int(RATE * BLOCK_S)
    try:
        stream = sd.RawInputStream(samplerate=RATE, blocksize=frames, device=index,
                                   channels=1, dtype="int16",
                                   callback=lambda data, _n, _t, _s: heard.put(bytes(data)))
    except sd.PortAudioError as exc:
        raise InputError(f"the input device {index} cannot record 16 kHz 16-bit mono: {exc}",
                         "--microphone") from None
    with stream:
        while True:
            yield heard.get()
