"""EXR frames: half RGBA beauty, AOV layers, compression, metadata, atomic writes."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import OpenEXR
import pytest

from diviseme.errors import RenderError
from diviseme.render import exr


def _layers(h=6, w=8):
    rng = np.random.default_rng(1)
    return {"RGBA": rng.random((h, w, 4), dtype=np.float32),
            "depth": rng.random((h, w), dtype=np.float32) * 3,
            "normal": rng.random((h, w, 3), dtype=np.float32),
            "albedo": rng.random((h, w, 3), dtype=np.float32)}


def test_frame_has_half_beauty_float_depth_and_our_header(tmp_path):
    layers = _layers()
    meta = {"stage": "/shots/a.usda", "frame": 1001, "timeCode": 1001.0,
            "framesPerSecond": Fraction(24000, 1001), "variant": "scalar_rgb", "spp": 8,
            "au/au01_roundedTeethClose": 0.25}
    path = exr.write_frame(exr.frame_path(tmp_path, "a", 1001), layers, meta, "dwaa")
    assert path.name == "a.1001.exr"
    with OpenEXR.File(str(path)) as f:
        channels = f.channels()
        rgba = channels["RGBA"].pixels
        assert rgba.dtype == np.float16
        assert np.allclose(rgba, layers["RGBA"], atol=2e-3)
        assert channels["depth.Z"].pixels.dtype == np.float32
        assert np.allclose(channels["depth.Z"].pixels, layers["depth"])
    got = exr.read_header(path)
    assert got["compression"] == OpenEXR.DWAA_COMPRESSION
    assert got["stage"] == "/shots/a.usda" and got["spp"] == 8
    assert got["au/au01_roundedTeethClose"] == pytest.approx(0.25)
    assert tuple(got["framesPerSecond"]) == (24000, 1001)
    assert exr.is_complete(path)
    assert path.stat().st_mode & 0o044  # readable by the review tools of others


def test_when_the_write_fails_then_no_file_is_left(tmp_path):
    layers = _layers()
    layers["depth"] = np.zeros((3, 3), np.float32)  # does not match the beauty's size
    target = exr.frame_path(tmp_path, "a", 1002)
    with pytest.raises(RenderError):
        exr.write_frame(target, layers, {"frame": 1002})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("compression", list(exr.COMPRESSION))
def test_a_truncated_frame_is_not_complete(tmp_path, compression):
    # 40 lines: several chunks for every compression, so a cut loses whole ones
    path = exr.write_frame(exr.frame_path(tmp_path, "a", 1003), _layers(h=40, w=16),
                           {"frame": 1003}, compression)
    data = path.read_bytes()
    assert exr.is_complete(path)
    for cut in (len(data) // 2, len(data) - 1):
        path.write_bytes(data[:cut])
        assert exr.read_header(path)["frame"] == 1003  # the header alone looks fine
        assert not exr.is_complete(path), f"cut to {cut} of {len(data)} bytes"
    broken = exr.frame_path(tmp_path, "b", 1003)
    broken.write_bytes(b"\x76\x2f\x31\x01garbage")
    assert not exr.is_complete(broken)
    assert not exr.is_complete(tmp_path / "missing.1003.exr")


def test_a_frame_of_an_earlier_version_with_a_normal_layer_is_complete_for_review_only(tmp_path):
    layers = _layers()
    path = exr.write_frame(exr.frame_path(tmp_path, "a", 1004), layers, {"frame": 1004})
    with OpenEXR.File(str(path)) as f:
        channels = {("normal." + k[2:] if k.startswith("N.") else k): v.pixels
                    for k, v in f.channels().items()}
    old = tmp_path / "old.1004.exr"
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION}, channels) as f:
        f.write(str(old))
    assert exr.is_complete(path) and exr.is_complete(path, legacy=True)
    assert not exr.is_complete(old)  # a resumed render makes it again, with N
    assert exr.is_complete(old, legacy=True)  # preview still reads it
