"""say in ten eSpeak NG languages: every phone shaped by its features, and the articulation
table holds on the posed head (bilabials closed, rounded vowels rounded, Spanish B open)."""

from __future__ import annotations

import espeakng_loader
import pytest

from diviseme.console import main
from diviseme.measure.check import judge
from diviseme.measure.mouth import measure_stage
from diviseme.phone_features import feature_rules, table_phonemes, voice_table
from diviseme.phonemes import PAUSE, default_phoneme_set
from diviseme.speech import espeak
from diviseme.speech.espeak_inventory import read_tables
from diviseme.speech.synthesis import speak

LINES = {
    "fr": "Bonjour, je voudrais un peu de pain. Il a vu la lune.",
    "de": "Guten Morgen, der Pfeffer ist für Müller schön.",
    "es": "El lobo bebe agua, hablamos de Barcelona.",
    "it": "Buongiorno, vorrei un caffè, per favore.",
    "pt": "Bom dia, obrigado pela ajuda.",
    "nl": "Goedemorgen, ik wil graag een kopje koffie.",
    "pl": "Dzień dobry, proszę o szklankę wody.",
    "ru": "Здравствуйте, меня зовут Борис.",
    "ja": "こんにちは、おげんきですか。ありがとうございます。",
    "cmn": "你好，我们明天见面吧。",
}


@pytest.mark.parametrize("language", sorted(LINES))
def test_say_maps_every_phone_of_the_language_and_rests_only_in_its_pauses(language):
    speech = speak(LINES[language], voice=language)  # unknown="error": none may be unknown
    pauses = espeak_pause_labels()
    for phone in speech.utterance.phones:
        assert phone.symbol in default_phoneme_set()
        if phone.symbol == PAUSE:
            assert phone.label is None or phone.label in pauses, phone
        else:
            assert phone.label not in pauses
    spoken = [p for p in speech.utterance.phones if p.symbol != PAUSE]
    assert len(spoken) >= 15 and all(p.word is not None for p in spoken)


def espeak_pause_labels() -> set[str]:
    from diviseme.alphabets import get_alphabet

    return set(get_alphabet("espeak").pauses)


@pytest.mark.parametrize("language", sorted(LINES))
def test_say_in_the_language_meets_the_articulation_table_on_the_posed_head(language, tmp_path):
    shot = tmp_path / "shot.usda"
    assert main(["say", LINES[language], "--voice", language, "-o", str(shot), "-q"]) == 0
    judged = judge(measure_stage(shot))
    bad = [(j.phoneme, j.class_name, j.quantity, round(j.value, 2)) for j in judged if not j.ok]
    assert bad == []
    classes = {j.class_name for j in judged}
    assert "bilabial" in classes  # each line closes the lips somewhere, and they closed
    if language == "fr":  # /y/ of vu and lune: rounded, judged as u:
        rounded = [j for j in judged if j.class_name == "rounded"]
        assert {j.quantity for j in rounded} == {"width_ratio", "protrusion_mm", "aperture_mm"}
        assert len(rounded) >= 6
    if language == "es":  # B of lobo, bebe, hablamos, Barcelona: near, never closed
        open_lips = [j for j in judged if j.class_name == "bilabial-approximant"]
        assert len(open_lips) >= 5 and all(j.value >= 1.25 for j in open_lips)


def test_german_pf_closes_the_lips_then_meets_the_teeth(tmp_path):
    speech = speak("Pfeffer", voice="de")
    parts = [p.symbol for p in speech.utterance.phones if p.label == "pF"]
    assert parts == ["p", "f"]
    shot = tmp_path / "pf.usda"
    assert main(["say", "Der Pfeffer, die Pfanne.", "--voice", "de", "-o", str(shot), "-q"]) == 0
    judged = [j for j in judge(measure_stage(shot)) if j.phoneme in ("p", "f")]
    assert {j.class_name for j in judged} == {"bilabial", "labiodental"} and all(j.ok for j in judged)


def test_french_y_takes_the_rounded_u_and_spanish_b_the_partial_bilabial():
    fr = table_phonemes(voice_table(espeak.find_voice("fr", espeak.voices()).identifier))
    es = table_phonemes(voice_table(espeak.find_voice("es", espeak.voices()).identifier))
    assert fr["y"] == ("u:",) and es["B"] == ("B",) and es["b"] == ("b",)
    from diviseme.visemes import default_viseme_table

    table = default_viseme_table()
    assert table.group_of("B") == "C1" and 0.0 < table.degree("B") < 1.0
    assert table.degree("b") == 1.0


def test_every_phoneme_of_every_installed_espeak_table_has_a_shape():
    """The data file covers the installed eSpeak NG: every sounding phoneme of every table
    (phontab) maps to SAMPA phonemes of the inventory; only the palatalisation mark ';'
    makes none (its time joins the phone before)."""
    tables = read_tables(espeakng_loader.get_data_path() + "/phontab")
    inventory = default_phoneme_set()
    silent = set()
    for name, table in tables.items():
        mapped = table_phonemes(name)
        for mnemonic in table["phonemes"]:
            assert mnemonic in mapped, (name, mnemonic)
            assert all(s in inventory for s in mapped[mnemonic])
            if not mapped[mnemonic]:
                silent.add(mnemonic)
    assert silent <= {";", "_j"}
    for voice in espeak.voices():
        assert voice_table(voice.identifier) is not None, voice.identifier


@pytest.mark.parametrize("ipa, sampa", [
    ("y", ("u:",)), ("ø", ("U",)), ("œ̃", ("O:",)), ("ɛ̃", ("e",)), ("a", ("A:",)),
    ("ɯᵝ", ("u:",)), ("ʁ", ("g",)), ("β", ("B",)), ("ɸ", ("B",)), ("pf", ("p", "f")),
    ("t͡ʃ", ("tS",)), ("ʂ", ("S",)), ("ɕ", ("S",)), ("aɪ", ("aI",)), ("ʋ", ("v",)),
    ("ɥ", ("w",)), ("ç", ("h",)), ("ɲ", ("n",)), ("kʰ", ("k",)), ("ʔ", ("h",)),
])
def test_ipa_features_give_the_nearest_english_phoneme(ipa, sampa):
    assert feature_rules().to_sampa(ipa) == sampa


def test_every_place_and_manner_of_the_chart_has_a_rule():
    from diviseme.phone_features import Features

    rules = feature_rules()
    places = {p for p, _, _ in rules.consonants.values()}
    manners = {m for _, m, _ in rules.consonants.values()}
    for place in places:
        for manner in manners:
            for voiced in (False, True):
                assert rules.nearest(Features("", False, place=place, manner=manner,
                                              voiced=voiced))


def test_a_rule_naming_a_phoneme_the_inventory_lacks_is_refused():
    import copy

    from diviseme.datafiles import bundled
    from diviseme.errors import DatabaseError
    from diviseme.phone_features import FeatureRules

    data = copy.deepcopy(bundled("phone_features.json", "diviseme.PhoneFeatures"))
    data["rules"]["consonants"][0]["sampa"] = "mm"
    with pytest.raises(DatabaseError, match="unknown phoneme 'mm'"):
        FeatureRules(data)


def test_a_partial_degree_outside_0_to_1_is_refused():
    import copy

    from diviseme.datafiles import bundled
    from diviseme.errors import DatabaseError
    from diviseme.visemes import VisemeTable

    data = copy.deepcopy(bundled("visemes.json", "diviseme.VisemeTable"))
    rule = next(r for r in data["rules"] if r["members"] == ["B"])
    rule["degree"] = 1.5
    with pytest.raises(DatabaseError, match="a rule's degree is a fraction"):
        VisemeTable(data)


def test_a_language_espeak_does_not_have_is_refused_naming_the_list_command(capsys, tmp_path):
    code = main(["say", "Hallo.", "--voice", "xx-nope", "-o", str(tmp_path / "x.usda")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1
    assert "unknown voice 'xx-nope'" in err[0] and "diviseme say --list-voices" in err[0]
