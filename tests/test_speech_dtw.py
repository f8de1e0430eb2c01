"""sync --language: a take in any eSpeak NG language aligned by DTW against eSpeak NG's reading."""

from __future__ import annotations

import numpy as np
import pytest
from espeak_variant import boundary_errors, render

from diviseme.console import main
from diviseme.errors import SpeechError
from diviseme.speech import dtw_alignment
from diviseme.speech.audio import Audio, write_wav

LINES = {
    "de": "Guten Morgen, der Pfeffer ist für Müller schön, und wir fahren morgen nach Berlin.",
    "fr": "Bonjour, je voudrais un peu de pain, et il a vu la lune hier soir.",
    "es": "El lobo bebe agua, y mañana hablamos de Barcelona con mi hermano.",
    "it": "Buongiorno, vorrei un caffè, per favore, e poi andiamo al mare.",
    "ru": "Здравствуйте, меня зовут Борис, я живу в Москве.",
}


@pytest.mark.parametrize("language", sorted(LINES))
def test_a_take_in_another_voice_pitch_and_rate_aligns_within_50_ms_for_90_percent(language):
    # the take: voice variant f3, pitch 70, 140 words a minute; the aligner's own reading:
    # the default voice, pitch 50, 175 words a minute
    take, truth = render(LINES[language], language, "f3", 70, 140)
    result = dtw_alignment.align(take, LINES[language], language)
    errors = boundary_errors(result.utterance.phones, truth)
    assert len(errors) > 30
    assert (errors <= 0.05).mean() >= 0.9, (language, np.round(errors, 3))
    assert result.confidence >= dtw_alignment.MIN_CONFIDENCE
    assert result.utterance.meta["aligner"] == "dtw-espeak-ng"
    assert result.utterance.phones[-1].end == pytest.approx(take.duration)


def test_sync_language_de_aligns_a_german_take_and_saves_its_phones(tmp_path, capsys):
    from diviseme.readers import read_utterance

    text = LINES["de"]
    take, truth = render(text, "de", "m3", 40, 150)
    wav = write_wav(tmp_path / "take.wav", take.samples, take.rate, bits=16)
    grid = tmp_path / "take.TextGrid"
    assert main(["sync", str(wav), "--language", "de", "--transcript", text,
                 "--save-alignment", str(grid), "-o", str(tmp_path / "take.usda")]) == 0
    said = capsys.readouterr()
    assert "aligned 14 words" in said.out + said.err
    assert (tmp_path / "take.usda").is_file()
    saved = read_utterance(str(grid), alphabet="sampa").phones
    errors = boundary_errors(saved, truth)
    assert (errors <= 0.05).mean() >= 0.9, np.round(errors, 3)
    assert "pF" in {p.label for p in truth} and {"p", "f", "B"} - {p.symbol for p in saved} == {"B"}


def test_a_transcript_that_is_not_the_take_is_refused():
    take, _ = render(LINES["de"], "de", "f3", 70, 140)
    with pytest.raises(SpeechError, match="does not match the transcript: alignment confidence"):
        dtw_alignment.align(take, "Ein ganz anderer Satz, der nichts mit der Aufnahme zu tun "
                                  "hat, wirklich nicht.", "de")


def test_silence_is_refused_before_anything_is_spoken():
    with pytest.raises(SpeechError, match="silent"):
        dtw_alignment.align(Audio(np.zeros(16000, np.float32), 16000, "silence.wav"), "Hallo.",
                            "de")


def test_sync_with_a_language_espeak_does_not_have_names_the_list_command(tmp_path, capsys):
    take, _ = render("Hallo.", "de")
    wav = write_wav(tmp_path / "take.wav", take.samples, take.rate, bits=16)
    code = main(["sync", str(wav), "--language", "xx-nope", "--transcript", "Hallo.",
                 "-o", str(tmp_path / "take.usda")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1
    assert "unknown voice 'xx-nope'" in err[0] and "diviseme say --list-voices" in err[0]
    assert not (tmp_path / "take.usda").exists()


def test_english_keeps_pocketsphinx(tmp_path):
    from diviseme.pipeline import ShotSettings, Source
    from diviseme.pipeline.shot import read_source

    take, _ = render("The birch canoe slid on the smooth planks.", "en-us", "m3", 50, 160)
    wav = write_wav(tmp_path / "take.wav", take.samples, take.rate, bits=16)
    spoken = read_source(ShotSettings(source=Source("audio", str(wav),
                                                    "The birch canoe slid on the smooth planks.",
                                                    language="en-us")))
    assert spoken.utterance.meta["aligner"] == "pocketsphinx"


def test_a_ten_second_warp_is_banded_and_exact_on_a_known_path():
    # b is a repeated with every third frame doubled: the path must follow that stretch
    rng = np.random.default_rng(3)
    a = rng.normal(size=(1000, 26)).astype(np.float32)
    index = np.repeat(np.arange(1000), [2 if k % 3 == 0 else 1 for k in range(1000)])
    b = a[index] + rng.normal(scale=0.05, size=(len(index), 26)).astype(np.float32)
    w = dtw_alignment.warp(a, b)
    assert w.path[0].tolist() == [0, 0] and w.path[-1].tolist() == [999, len(index) - 1]
    assert np.all(np.diff(w.path, axis=0) >= 0)
    first = {int(j): int(i) for i, j in w.path}
    assert all(first[j] == index[j] for j in range(len(index)))
    assert w.rank > 0.99
