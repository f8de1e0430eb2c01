"""The review movie: as many pictures as frames at the shot's rate, sound fitted to the frame
range, a timecode from the first frame, BT.709 tags; read back by decoding the file."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from render_fixtures import build_head_stage

from diviseme.console import main
from diviseme.render.movie import fit_audio, movie_frames, probe, timecode
from diviseme.speech.audio import read_audio

SMALL = ["--resolution", "32x24", "--spp", "1", "--quiet"]


@pytest.mark.parametrize("frame, fps, expected", [
    (1001, Fraction(24), "00:00:41:17"),
    (1001, Fraction(24000, 1001), "00:00:41:17"),  # counted at the nominal 24
    (1000, Fraction(25), "00:00:40:00"),
    (0, Fraction(30), "00:00:00:00"),
    (24 * 3600 + 1, Fraction(24), "01:00:00:01"),
    (24 * 86400 + 5, Fraction(24), "00:00:00:05"),  # past 24 hours it wraps, as a deck does
])
def test_timecode_counts_frames_from_zero_at_the_nominal_rate(frame, fps, expected):
    assert timecode(frame, fps) == expected


def test_when_frames_are_contiguous_then_each_is_one_movie_frame():
    assert movie_frames([1003, 1001, 1002]) == [1001, 1002, 1003]


def test_when_frames_are_stepped_then_each_is_held_for_its_step():
    assert movie_frames([1001, 1003, 1005]) == [1001, 1001, 1003, 1003, 1005, 1005]
    assert movie_frames([1001, 1004, 1005]) == [1001, 1001, 1001, 1004, 1005]


def test_when_the_sound_is_longer_than_the_frames_then_it_is_cut_at_the_last_frame(shared_data):
    sound = read_audio(shared_data / "audio" / "arctic_a0009.wav")
    out = fit_audio(sound.samples, sound.rate, 1003, 10, 1001.0, Fraction(24))
    skip = round(2 * sound.rate / 24)
    assert len(out) == round(10 * sound.rate / 24)
    np.testing.assert_array_equal(out, sound.samples[skip:skip + len(out)])


def test_when_the_sound_starts_after_the_first_frame_then_silence_comes_before_it(shared_data):
    sound = read_audio(shared_data / "audio" / "arctic_a0009.wav")
    frames = round(sound.duration * 24) + 30  # longer than the take
    out = fit_audio(sound.samples, sound.rate, 1001, frames, 1005.0, Fraction(24))
    lead = round(4 * sound.rate / 24)
    assert len(out) == round(frames * sound.rate / 24)
    assert not out[:lead].any()
    np.testing.assert_array_equal(out[lead:lead + sound.frames], sound.samples)
    assert not out[lead + sound.frames:].any()


def test_fitted_sound_lasts_exactly_the_frames_at_an_ntsc_rate():
    out = fit_audio(np.ones(1000, np.float32), 48000, 1, 1001, 1.0, Fraction(24000, 1001))
    assert len(out) == 1001 * 2002  # 1001 frames of 1001/24000 s at 48 kHz


def _shot(tmp_path, shared_data, audio_start: float | None, name="ball"):
    from pxr import Sdf, Usd, UsdMedia

    path = build_head_stage(tmp_path / f"{name}.usda")
    if audio_start is not None:
        stage = Usd.Stage.Open(str(path))
        audio = UsdMedia.SpatialAudio.Define(stage, "/Audio")
        audio.CreateFilePathAttr(Sdf.AssetPath(str(shared_data / "audio" / "arctic_a0009.wav")))
        audio.CreateStartTimeAttr(audio_start)
        stage.GetRootLayer().Save()
    return path


@pytest.mark.slow
@pytest.mark.parametrize("frames, audio_start, movie_count", [
    ("1001-1004", 1001.0, 4),  # sound longer than the shot: cut
    ("1002-1004", 1003.0, 3),  # sound starting inside the range: silence before it
    ("1001-1004", None, 4),  # silent: no extra frame
    ("1001-1004x2", 1001.0, 4),  # stepped: each frame held for two
])
def test_movie_has_a_picture_per_frame_the_sound_of_the_range_and_its_timecode(
        tmp_path, shared_data, frames, audio_start, movie_count):
    shot = _shot(tmp_path, shared_data, audio_start)
    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), "--frames", frames, *SMALL]) == 0
    assert main(["preview", str(out), "-o", str(tmp_path / "review"), "--quiet"]) == 0
    exrs = sorted(out.glob("ball.*.exr"))
    info = probe(tmp_path / "review" / "ball.mp4")
    first = int(exrs[0].name.split(".")[1])
    assert info.frames == movie_count
    if "x" not in frames:
        assert info.frames == len(exrs)
    assert info.fps == Fraction(24)
    assert info.timecode == timecode(first, Fraction(24))
    assert info.colour == "tv, bt709, progressive"
    if audio_start is None:
        assert info.audio_seconds is None
    else:  # AAC is decoded in whole packets; the edit list trims them to within a sample or two
        assert info.audio_seconds == pytest.approx(movie_count / 24, abs=1e-3)


@pytest.mark.slow
def test_the_movie_picture_is_the_frame_in_bt709_encoding(tmp_path, shared_data):
    """The decoded movie's middle row matches the proxy converted to gamma 2.4 Rec.709."""
    import imageio_ffmpeg
    import OpenImageIO as oiio

    from diviseme.render import colour
    from diviseme.render.review import to_display

    shot = _shot(tmp_path, shared_data, None)
    out = tmp_path / "renders"
    assert main(["render", str(shot), "-o", str(out), "--frames", "1002", "--resolution",
                 "64x48", "--spp", "4", "--quiet"]) == 0
    assert main(["preview", str(out), "-o", str(tmp_path / "review"), "--quiet"]) == 0
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "review" / "ball.mp4"),
                                        output_params=["-vf", "scale=in_color_matrix=bt709:in_range=tv"])
    meta = next(reader)
    picture = np.frombuffer(next(reader), np.uint8).reshape(meta["size"][1], meta["size"][0], 3)
    expected = to_display(out / "ball.1002.exr", colour.REC709_DISPLAY).get_pixels(oiio.FLOAT)
    row = slice(30, 40)  # below the burnt-in label
    err = np.abs(picture[row].astype(float) / 255 - expected[row, :, :3])
    assert err.mean() < 0.02  # H.264 at CRF 18, 4:2:0 chroma; the sRGB-encoded proxy is 0.03 off


def _decoded(path, matrix: str) -> np.ndarray:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(
        str(path), output_params=["-vf", f"scale=in_color_matrix={matrix}:in_range=tv"])
    meta = next(reader)
    w, h = meta["size"]
    return np.frombuffer(next(reader), np.uint8).reshape(h, w, 3).astype(int)


def test_colour_bars_go_through_the_bt709_matrix_the_stream_is_tagged_with(tmp_path):
    """Saturated bars read back with the BT.709 matrix within H.264's rounding; read with
    BT.601's, as an untagged file would be, the colours are visibly off."""
    import OpenImageIO as oiio

    from diviseme.render.movie import make_movie

    bars = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1],
                     [0.5, 0.25, 0.75], [0.2, 0.6, 0.3]], np.float32)
    picture = np.repeat(np.repeat(bars[None], 32, axis=0), 16, axis=1)  # 32 x 128
    buf = oiio.ImageBuf(oiio.ImageSpec(128, 32, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), picture)
    png = tmp_path / "bars.png"
    assert buf.write(str(png), oiio.UINT8)
    movie = make_movie([(1, png), (2, png)], Fraction(25), tmp_path / "bars.mp4")
    expected = np.round(picture * 255).astype(int)
    inner = (slice(8, 24), np.r_[[range(16 * i + 4, 16 * i + 12) for i in range(8)]].ravel())
    good = np.abs(_decoded(movie, "bt709") - expected)[inner]
    wrong = np.abs(_decoded(movie, "bt601") - expected)[inner]
    assert good.max() <= 6 and good.mean() < 1.5
    assert wrong.max() > 15
    assert probe(movie).frames == 2 and probe(movie).timecode == "00:00:00:01"


def test_when_the_audio_has_a_media_offset_then_the_file_is_heard_from_that_point(shared_data):
    sound = read_audio(shared_data / "audio" / "arctic_a0009.wav")
    out = fit_audio(sound.samples, sound.rate, 1001, 12, 1001.0, Fraction(24), media_offset=0.5)
    skip = sound.rate // 2
    np.testing.assert_array_equal(out, sound.samples[skip:skip + len(out)])


def test_the_stage_media_offset_reaches_the_movie(tmp_path, shared_data):
    from pxr import Usd, UsdMedia

    from diviseme.render.review import read_speech

    shot = _shot(tmp_path, shared_data, 1001.0)
    stage = Usd.Stage.Open(str(shot))
    UsdMedia.SpatialAudio(stage.GetPrimAtPath("/Audio")).CreateMediaOffsetAttr(0.25)
    stage.GetRootLayer().Save()
    assert read_speech(str(shot), Fraction(24)).audio_offset == 0.25


def test_an_ntsc_rate_movie_runs_at_24000_over_1001_with_its_sound_to_the_frame(tmp_path,
                                                                               shared_data):
    import OpenImageIO as oiio

    from diviseme.render.movie import make_movie

    buf = oiio.ImageBuf(oiio.ImageSpec(32, 24, 3, oiio.FLOAT))
    oiio.ImageBufAlgo.fill(buf, (0.5, 0.4, 0.3))
    png = tmp_path / "grey.png"
    assert buf.write(str(png), oiio.UINT8)
    fps = Fraction(24000, 1001)
    pictures = [(f, png) for f in range(1001, 1025)]
    movie = make_movie(pictures, fps, tmp_path / "ntsc.mp4",
                       shared_data / "audio" / "arctic_a0009.wav", 1001.0)
    info = probe(movie)
    assert (info.frames, info.fps, info.timecode) == (24, fps, "00:00:41:17")
    assert info.audio_seconds == pytest.approx(24 * 1001 / 24000, abs=1e-3)
