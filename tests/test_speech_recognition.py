"""Audio-only sync: phones recognised by PocketSphinx's phone loop, non-speech refused, the TextGrid."""

from __future__ import annotations

import numpy as np
import pytest

from diviseme.console import main
from diviseme.errors import SpeechError
from diviseme.phonemes import PAUSE
from diviseme.pipeline import ShotSettings, Source
from diviseme.readers import read_utterance
from diviseme.speech.audio import Audio, read_audio, write_wav
from diviseme.speech.recognition import recognise
from diviseme.speech.scoring import boundary_agreement

RATE = 16000


def _speech(utterance) -> list[tuple[str, float, float]]:
    return [(p.symbol, p.start, p.end) for p in utterance.phones if p.symbol != PAUSE]


@pytest.fixture(scope="module")
def harvard(shared_data):
    audio = read_audio(shared_data / "audio" / "harvard-sentences-list30.16k.wav")
    gentle = read_utterance(shared_data / "alignments" / "gentle" /
                            "forced-harvard-sentences-list30.json")
    return recognise(audio), gentle


def test_when_harvard_is_synced_without_text_then_most_gentle_boundaries_are_within_50ms(harvard):
    result, gentle = harvard
    agreement = boundary_agreement(_speech(gentle), _speech(result.utterance), 0.05)
    # measured 197/309 = 63.8 % (make eval prints it beside the transcript's 85.8 %)
    assert agreement.boundaries == 309
    assert agreement.share >= 0.60, f"{agreement.hits}/{agreement.boundaries}"
    heard = len(_speech(result.utterance))
    assert 0.9 * 266 <= heard <= 1.2 * 266  # Gentle has 266 speech phones
    assert 0.85 <= result.confidence <= 1.0
    assert result.words == ()
    assert result.utterance.meta["aligner"] == "pocketsphinx-allphone"


def test_when_arctic_is_synced_without_text_then_its_bilabials_are_heard_and_timed(shared_data):
    result = recognise(read_audio(shared_data / "audio" / "arctic_a0009.wav"))
    hts = read_utterance(shared_data / "alignments" / "hts" / "arctic_a0009_phone.lab")
    agreement = boundary_agreement(_speech(hts), _speech(result.utterance), 0.05)
    assert agreement.share >= 0.9, f"{agreement.hits}/{agreement.boundaries}"  # measured 36/39
    phones = result.utterance.phones
    for ref in (p for p in hts.phones if p.symbol in ("p", "b", "m")):  # sharply, table
        at = [p for p in phones if p.start <= ref.mid < p.end]
        assert at and at[0].symbol in ("p", "b", "m"), (ref, at)


def _noise(kind: str, seconds: float = 3.0) -> np.ndarray:
    rng = np.random.default_rng(7)
    n = int(RATE * seconds)
    t = np.arange(n) / RATE
    if kind == "white":
        return 0.1 * rng.standard_normal(n)
    if kind == "pink":
        spectrum = np.fft.rfft(rng.standard_normal(n))
        f = np.arange(len(spectrum))
        f[0] = 1
        x = np.fft.irfft(spectrum / np.sqrt(f), n)
        return 0.1 * x / np.std(x)
    if kind == "chord":  # C major, sustained
        return 0.1 * sum(np.sin(2 * np.pi * f * t) for f in (261.63, 329.63, 392.0))
    if kind == "melody":  # plucked notes with harmonics, four a second
        x = np.zeros(n)
        notes = (261.63, 293.66, 329.63, 349.23, 392.0, 440.0, 493.88, 523.25)
        step = RATE // 4
        for i in range(n // step):
            tt = np.arange(step) / RATE
            f = notes[rng.integers(len(notes))]
            x[i * step:(i + 1) * step] = 0.2 * np.exp(-3 * tt) * sum(
                np.sin(2 * np.pi * f * h * tt) / h for h in (1, 2, 3, 4))
        return x
    return np.zeros(n)


@pytest.mark.parametrize("kind, needle", [
    ("white", "does not sound like speech"), ("pink", "does not sound like speech"),
    ("chord", "does not sound like speech"), ("melody", "does not sound like speech"),
    ("silence", "the audio is silent"),
])
def test_when_audio_without_speech_is_synced_without_text_then_it_is_refused_in_one_line(
        tmp_path, capsys, kind, needle):
    wav = tmp_path / f"{kind}.wav"
    write_wav(wav, _noise(kind).astype(np.float32), RATE, bits=16)
    out = tmp_path / "out"
    assert main(["sync", str(wav), "-o", str(out / "shot.usda"),
                 "--save-alignment", str(out / "take.TextGrid")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"diviseme sync: error: {wav}: "), err
    assert needle in err[0], err[0]
    assert not out.exists() or not any(out.iterdir())


def test_when_noise_is_recognised_then_the_confidence_names_the_share_heard():
    with pytest.raises(SpeechError, match=r"hears phones in 0 % of its sounding frames"):
        recognise(Audio(_noise("white").astype(np.float32), RATE))


def test_when_a_take_is_synced_without_text_then_the_textgrid_holds_the_recognised_phones(
        shared_data, tmp_path, capsys, sample_head):
    wav = shared_data / "audio" / "arctic_a0009.wav"
    grid = tmp_path / "take.TextGrid"
    assert main(["sync", str(wav), "--save-alignment", str(grid),
                 "-o", str(tmp_path / "shot.usda")]) == 0
    err = capsys.readouterr().err
    assert "recognised 3" in err and "(no transcript), confidence 1.00" in err, err
    back = read_utterance(grid)
    again = recognise(read_audio(wav)).utterance
    assert [p.symbol for p in back.phones if p.symbol != PAUSE] == \
        [p.symbol for p in again.phones if p.symbol != PAUSE]
    assert back.phones[-1].end == pytest.approx(again.phones[-1].end, abs=1e-6)
    assert (tmp_path / "shot.anim.usdc").is_file()


def test_when_an_audio_source_has_no_transcript_then_the_settings_accept_it():
    settings = ShotSettings(source=Source("audio", "take.wav"))
    assert settings.source.text is None


def test_when_the_bigram_is_trained_again_then_it_is_the_shipped_file(tmp_path, repo_root):
    from diviseme.speech.bigram_training import main as train

    assert train(["-o", str(tmp_path / "bigram.arpa")]) == 0
    shipped = repo_root / "plugin" / "data" / "phone-bigram.arpa"
    assert (tmp_path / "bigram.arpa").read_bytes() == shipped.read_bytes()
    lines = shipped.read_text().splitlines()
    assert lines[:3] == ["\\data\\", "ngram 1=42", "ngram 2=1681"]
    # each phone's next-phone probabilities sum to one (every pair is listed)
    sums: dict[str, float] = {}
    for line in lines[lines.index("\\2-grams:") + 1:]:
        if "\t" in line:
            lp, pair = line.split("\t")
            sums[pair.split()[0]] = sums.get(pair.split()[0], 0.0) + 10 ** float(lp)
    assert len(sums) == 41 and all(abs(s - 1) < 2e-3 for s in sums.values()), sums
