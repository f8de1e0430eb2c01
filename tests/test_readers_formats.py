"""Each reader on small files written here: values read, formats told apart, errors named."""

from __future__ import annotations

import json

import pytest

from diviseme.errors import DivisemeError, InputError, UnknownPhonemeError
from diviseme.phonemes import default_phoneme_set
from diviseme.readers import FORMATS, format_of, read_utterance, write_textgrid


def write(tmp_path, name: str, text: str, encoding: str = "utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


def spans(utterance):
    return [(p.symbol, round(p.start, 6), round(p.end, 6)) for p in utterance.phones]


# --- MBROLA .pho ---------------------------------------------------------------------------

PHO = """; "affluence" in SAMPA
_ 50
{ 120 0 110 50 130
f 80
l 60 ; a comment after a phone
u: 110
@ 70
n 60
s 100 100 95
#
_ 40
"""


def test_pho_gives_durations_in_ms_and_pitch_pairs(tmp_path):
    u = read_utterance(write(tmp_path, "affluence.pho", PHO))
    assert u.symbols() == ["_", "{", "f", "l", "u:", "@", "n", "s", "_"]
    assert u.phones[1].start == pytest.approx(0.05)
    assert u.phones[1].end == pytest.approx(0.17)
    assert u.end == pytest.approx(0.69)
    assert u.meta["format"] == "pho" and u.meta["alphabet"] == "sampa"
    assert u.meta["pitch"] == [pytest.approx((0.05, 110)), pytest.approx((0.11, 130)),
                               pytest.approx((0.65, 95))]
    assert u.phones[3].where.endswith("affluence.pho:5")


def test_when_pitch_values_are_not_in_pairs_then_the_line_is_named(tmp_path):
    path = write(tmp_path, "odd.pho", "a 100 50\n")
    with pytest.raises(InputError, match=r"odd\.pho:1: pitch values must come in pairs"):
        read_utterance(path)


def test_when_a_duration_is_not_a_number_then_the_value_is_named(tmp_path):
    path = write(tmp_path, "bad.pho", "_ 10\np ten\n")
    with pytest.raises(InputError, match=r"bad\.pho:2: duration 'ten' is not a number"):
        read_utterance(path)


def test_when_a_duration_is_zero_then_the_phone_and_line_are_named(tmp_path):
    path = write(tmp_path, "zero.pho", "p 100\n{ 0\nt 50\n")
    with pytest.raises(InputError, match=r"zero\.pho:2: phoneme '\{' has duration 0 s"):
        read_utterance(path)


def test_when_a_phoneme_is_unknown_then_the_nearest_are_suggested(tmp_path):
    path = write(tmp_path, "unknown.pho", "p 100\nE: 100\nt 50\n")
    with pytest.raises(UnknownPhonemeError) as info:
        read_utterance(path, alphabet="sampa")
    message = str(info.value)
    assert message.startswith(f"{path}:2: unknown phoneme 'E:'; nearest known SAMPA: ")
    near = message.split("nearest known SAMPA: ")[1].split(" (")[0].split(", ")
    assert len(near) == 3 and set(near) <= set(default_phoneme_set().symbols)
    assert "(use --unknown rest to treat unknown symbols as rest)" in message
    assert message.endswith("xsampa reads it as e (--alphabet xsampa)")


def test_when_another_alphabet_knows_the_label_then_the_error_says_which(tmp_path):
    path = write(tmp_path, "arpa.pho", "p 100\nAH0 100\n")
    with pytest.raises(UnknownPhonemeError, match=r"arpa\.pho:2: unknown phoneme 'AH0'; .*; "
                                                  r"arpabet reads it as @ \(--alphabet arpabet\)$"):
        read_utterance(path, alphabet="sampa")


def test_when_unknown_is_rest_then_unknown_symbols_become_rest(tmp_path):
    path = write(tmp_path, "unknown.pho", "p 100\nE: 100\nt 50\n")
    u = read_utterance(path, alphabet="sampa", unknown="rest")
    assert u.symbols() == ["p", "_", "t"]
    assert u.phones[1].label == "E:"


def test_when_a_file_holds_only_comments_then_it_is_called_empty(tmp_path):
    path = write(tmp_path, "empty.pho", "; nothing here\n\n")
    with pytest.raises(InputError, match="the utterance is empty"):
        read_utterance(path)


# --- Praat TextGrid, long and short, UTF-8 and UTF-16 -------------------------------------

LONG = '''File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 0.6
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 0.6
        intervals: size = 2
        intervals [1]:
            xmin = 0
            xmax = 0.1
            text = ""
        intervals [2]:
            xmin = 0.1
            xmax = 0.6
            text = "two ""2"""
    item [2]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 0.6
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.1
            text = "sil"
        intervals [2]:
            xmin = 0.1
            xmax = 0.25
            text = "T"
        intervals [3]:
            xmin = 0.25
            xmax = 0.6
            text = "UW1"
'''

SHORT = '''File type = "ooTextFile"
Object class = "TextGrid"

0
0.6
<exists>
2
"IntervalTier"
"words"
0
0.6
2
0
0.1
""
0.1
0.6
"two ""2"""
"TextTier"
"events"
0
0.6
1
0.3
"click"
'''


def test_long_textgrid_reads_phones_words_and_stress(tmp_path):
    u = read_utterance(write(tmp_path, "two.TextGrid", LONG))
    assert spans(u) == [("_", 0.0, 0.1), ("t", 0.1, 0.25), ("u:", 0.25, 0.6)]
    assert u.words == ('two "2"',)
    assert [p.word for p in u.phones] == [None, 0, 0]
    assert u.phones[2].stress == 1 and u.phones[2].label == "UW1"
    assert u.meta == {"format": "textgrid", "alphabet": "arpabet", "tier": "phones",
                      "tiers": ["words", "phones"],
                      "alphabet_reason": "detected arpabet (arpabet knows 2 of 2 phone labels; "
                                         "next best sampa knows 1)"}
    assert "(tier 'phones' interval 2)" in u.phones[1].where


def test_short_textgrid_with_one_interval_tier_uses_it(tmp_path):
    path = write(tmp_path, "short.TextGrid", SHORT.replace('"two ""2"""', '"u:"'))
    u = read_utterance(path, alphabet="sampa")
    assert spans(u) == [("_", 0.0, 0.1), ("u:", 0.1, 0.6)]
    assert u.meta["tiers"] == ["words", "events"]


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-8-sig"])
def test_textgrid_in_utf16_or_with_a_bom_reads_the_same(tmp_path, encoding):
    text = LONG.replace('"T"', '"θ"').replace('"UW1"', '"uː"')
    u = read_utterance(write(tmp_path, "ipa.TextGrid", text, encoding))
    assert spans(u) == [("_", 0.0, 0.1), ("T", 0.1, 0.25), ("u:", 0.25, 0.6)]
    assert u.meta["alphabet"] == "ipa"


def test_when_the_tier_is_named_then_that_tier_is_read(tmp_path):
    text = LONG.replace('name = "phones"', 'name = "mine"')
    u = read_utterance(write(tmp_path, "two.TextGrid", text), tier="mine")
    assert u.meta["tier"] == "mine"
    assert spans(u) == [("_", 0.0, 0.1), ("t", 0.1, 0.25), ("u:", 0.25, 0.6)]
    assert u.words == ('two "2"',)


def test_when_the_tier_is_missing_then_the_tiers_there_are_listed(tmp_path):
    path = write(tmp_path, "two.TextGrid", LONG)
    with pytest.raises(InputError, match=r"no tier named 'segs'; the tiers are 'words' "
                                         r"\(IntervalTier\), 'phones' \(IntervalTier\)"):
        read_utterance(path, tier="segs")


def test_when_no_tier_looks_like_phones_then_the_error_lists_the_tiers(tmp_path):
    text = LONG.replace('name = "phones"', 'name = "tones"').replace('name = "words"',
                                                                     'name = "notes"')
    with pytest.raises(InputError, match=r"no phone tier .* the tiers are 'notes' .*'tones'.*--tier"):
        read_utterance(write(tmp_path, "x.TextGrid", text))


def test_when_a_textgrid_is_cut_short_then_the_error_says_so_with_a_line(tmp_path):
    path = write(tmp_path, "cut.TextGrid", LONG[: LONG.index('text = "T"')])
    with pytest.raises(InputError, match=r"cut\.TextGrid:\d+: the file ends where interval text"):
        read_utterance(path)


def test_when_a_textgrid_is_another_praat_object_then_it_is_refused(tmp_path):
    text = 'File type = "ooTextFile"\nObject class = "Pitch 1"\n0\n1\n'
    with pytest.raises(InputError, match='not a TextGrid: Object class is "Pitch 1"'):
        read_utterance(write(tmp_path, "p.TextGrid", text))


def test_when_intervals_overlap_then_the_interval_is_named(tmp_path):
    text = LONG.replace("xmin = 0.25", "xmin = 0.2")
    with pytest.raises(InputError, match=r"interval 3\): phoneme 'UW1' starts at 0.2 s, before the "
                                         r"previous one ends \(0.25 s\)"):
        read_utterance(write(tmp_path, "overlap.TextGrid", text))


def test_write_textgrid_round_trips_phones_and_words(tmp_path):
    u = read_utterance(write(tmp_path, "two.TextGrid", LONG))
    out = write_textgrid(u, tmp_path / "out" / "saved.TextGrid")
    again = read_utterance(out)
    assert spans(again) == spans(u)
    assert again.words == u.words
    assert [p.word for p in again.phones] == [None, 0, 0]
    assert again.meta["alphabet"] == "sampa"
    assert not list((tmp_path / "out").glob(".*tmp*"))


# --- HTK / HTS and Festival .lab -------------------------------------------------------------

HTK = """0 1000000 sil
1000000 2500000 t
2500000 6000000 uw
"""
HTS = """0 1000000 x^x-pau+t=uw@x_x/A:0
1000000 2500000 x^pau-t+uw=pau@1_1/A:0
2500000 6000000 pau^t-uw+pau=x@1_1/A:0
"""
FESTIVAL = """separator ;
nfields 1
#
    0.100000 125 pau
    0.250000 125 t
    0.600000 125 uw ; stress 1
"""


@pytest.mark.parametrize("text, fmt", [(HTK, "htk"), (HTS, "htk"), (FESTIVAL, "festival")])
def test_lab_files_are_told_apart_by_content_and_read_alike(tmp_path, text, fmt):
    path = write(tmp_path, "two.lab", text)
    assert format_of(path) == fmt
    u = read_utterance(path)
    assert u.meta["format"] == fmt
    assert spans(u) == [("_", 0.0, 0.1), ("t", 0.1, 0.25), ("u:", 0.25, 0.6)]


def test_festival_lab_without_header_is_still_festival(tmp_path):
    path = write(tmp_path, "nohead.lab", "0.1 26 pau\n0.3 26 m\n0.5 26 aa\n")
    assert format_of(path) == "festival"
    assert read_utterance(path).symbols() == ["_", "m", "Q"]


def test_hts_state_level_labels_merge_into_one_phone(tmp_path):
    lines = []
    for start, full in ((0, "x^x-pau+m=aa@x"), (5, "x^pau-m+aa=x@1"), (10, "pau^m-aa+x=x@1")):
        for state in range(5):
            t0, t1 = (start + state) * 100000, (start + state + 1) * 100000
            lines.append(f"{t0} {t1} {full}[{state + 2}]")
    u = read_utterance(write(tmp_path, "state.lab", "\n".join(lines) + "\n"))
    assert spans(u) == [("_", 0.0, 0.05), ("m", 0.05, 0.1), ("Q", 0.1, 0.15)]


def test_when_an_htk_line_has_too_few_fields_then_it_is_named(tmp_path):
    path = write(tmp_path, "short.lab", "0 100000 sil\n100000 t\n")
    with pytest.raises(InputError, match=r"short\.lab:2: expected 'start end label'"):
        read_utterance(path, format="htk")


def test_when_festival_times_go_backwards_then_the_line_is_named(tmp_path):
    path = write(tmp_path, "back.lab", "#\n0.1 125 pau\n0.3 125 t\n0.2 125 uw\n")
    with pytest.raises(InputError, match=r"back\.lab:4: phoneme 'uw' has duration -0.1 s"):
        read_utterance(path)


# --- Gentle and diviseme JSON --------------------------------------------------------------

GENTLE = {"transcript": "two",
          "words": [{"case": "success", "word": "two", "alignedWord": "two", "start": 0.1,
                     "end": 0.6, "phones": [{"duration": 0.15, "phone": "t_B"},
                                            {"duration": 0.35, "phone": "uw_E"}]},
                    {"case": "not-found-in-audio", "word": "lost"}]}


def test_gentle_json_gives_words_and_phones(tmp_path):
    path = write(tmp_path, "g.json", json.dumps(GENTLE))
    assert format_of(path) == "gentle"
    u = read_utterance(path)
    assert spans(u) == [("_", 0.0, 0.1), ("t", 0.1, 0.25), ("u:", 0.25, 0.6)]
    assert u.words == ("two",) and u.text == "two"
    assert u.phones[2].where.endswith("g.json: words[0].phones[1]")


def test_diviseme_json_with_durations_and_a_declared_alphabet(tmp_path):
    doc = {"schema": "diviseme.Utterance.1", "alphabet": "arpabet", "text": "two",
           "words": ["two"],
           "phonemes": [{"symbol": "sil", "duration": 0.1},
                        {"symbol": "T", "duration": 0.15, "word": 0},
                        {"symbol": "UW", "duration": 0.35, "word": 0, "stress": 1}]}
    path = write(tmp_path, "u.json", json.dumps(doc))
    assert format_of(path) == "json"
    u = read_utterance(path)
    assert spans(u) == [("_", 0.0, 0.1), ("t", 0.1, 0.25), ("u:", 0.25, 0.6)]
    assert u.meta["alphabet_reason"] == "arpabet (declared in the file)"
    assert u.phones[2].stress == 1 and u.phones[2].word == 0


def test_diviseme_json_with_start_and_end_fills_gaps_with_rest(tmp_path):
    doc = {"schema": "diviseme.Utterance.1",
           "phonemes": [{"symbol": "m", "start": 0.2, "end": 0.3},
                        {"symbol": "aI", "start": 0.3, "end": 0.5}]}
    u = read_utterance(write(tmp_path, "u.json", json.dumps(doc)))
    assert spans(u) == [("_", 0.0, 0.2), ("m", 0.2, 0.3), ("aI", 0.3, 0.5)]


@pytest.mark.parametrize("doc, message", [
    ({"schema": "diviseme.Utterance.9", "phonemes": []}, "newer than this reader"),
    ({"schema": "diviseme.Tracks.1", "phonemes": []}, "expected 'diviseme.Utterance.1'"),
    ({"schema": "diviseme.Utterance.1", "phonemes": {}}, "'phonemes' must be a list"),
    ({"schema": "diviseme.Utterance.1", "phonemes": [{"symbol": "p"}]},
     r'phonemes\[0\]: a phoneme needs "start" and "end", "start" and "duration", or "duration"'),
    ({"schema": "diviseme.Utterance.1", "phonemes": [{"symbol": 3, "duration": 1}]},
     "'symbol' must be a string"),
    ({"schema": "diviseme.Utterance.1", "phonemes": [{"symbol": "p", "duration": True}]},
     "duration true is not a JSON number"),
    ({"schema": "diviseme.Utterance.1", "phonemes": [{"symbol": "p", "duration": 1e999}]},
     "not a finite number"),
    ({"schema": "diviseme.Utterance.1", "phonemes": []}, "the utterance is empty"),
])
def test_when_diviseme_json_is_wrong_then_the_entry_is_named(tmp_path, doc, message):
    path = write(tmp_path, "u.json", json.dumps(doc).replace("Infinity", "1e999"))
    with pytest.raises(InputError, match=message):
        read_utterance(path, format="json")


# --- picking the format; not text; not the claimed format ------------------------------------

def test_formats_lists_every_reader():
    assert list(FORMATS) == ["pho", "textgrid", "htk", "festival", "gentle", "json"]


def test_when_the_extension_is_unknown_then_the_known_ones_are_listed(tmp_path):
    path = write(tmp_path, "two.txt", HTK)
    with pytest.raises(InputError, match=r"extension '\.txt'; known extensions are \.json, \.lab, "
                                         r"\.pho, \.textgrid, or give --format"):
        read_utterance(path)
    assert read_utterance(path, format="htk").symbols() == ["_", "t", "u:"]


def test_when_the_file_is_binary_then_it_is_not_text(tmp_path):
    path = tmp_path / "noise.pho"
    path.write_bytes(b"p 100\n\x00\x01\x02\xff")
    with pytest.raises(InputError, match=r"noise\.pho: not a text file"):
        read_utterance(path)


def test_when_the_file_is_not_utf8_then_the_byte_is_named(tmp_path):
    path = tmp_path / "latin1.pho"
    path.write_bytes("p 100\n\u00e9 100\n".encode("latin-1"))
    with pytest.raises(InputError, match=r"byte 6 \(0xe9\) is not valid utf-8"):
        read_utterance(path)


def test_when_a_textgrid_claims_to_be_pho_then_the_first_bad_line_is_named(tmp_path):
    path = write(tmp_path, "two.TextGrid", LONG)
    with pytest.raises(InputError, match=r"two\.TextGrid:1: duration 'type' is not a number"):
        read_utterance(path, format="pho")


def test_when_a_pho_file_claims_to_be_a_textgrid_then_it_is_refused(tmp_path):
    path = write(tmp_path, "a.pho", PHO)
    with pytest.raises(InputError, match=r'a\.pho:1: not a Praat text file: File type is "affluence"'):
        read_utterance(path, format="textgrid")


def test_when_the_file_does_not_exist_then_it_says_so(tmp_path):
    with pytest.raises(InputError, match=r"missing\.pho: file not found"):
        read_utterance(tmp_path / "missing.pho")


def test_when_tier_is_given_for_a_lab_file_then_it_is_a_usage_error(tmp_path):
    with pytest.raises(DivisemeError, match="--tier applies to TextGrid files"):
        read_utterance(write(tmp_path, "two.lab", HTK), tier="phones")


def test_multi_phone_labels_share_their_interval_evenly(tmp_path):
    path = write(tmp_path, "fire.pho", "f 100\n'aI@ 300\n")
    u = read_utterance(path, alphabet="espeak")
    assert spans(u) == [("f", 0.0, 0.1), ("aI", 0.1, 0.25), ("@", 0.25, 0.4)]
    assert [p.stress for p in u.phones] == [None, 1, None]
    assert {p.label for p in u.phones[1:]} == {"'aI@"}


def test_zero_length_markers_give_their_time_to_the_phone_before(tmp_path):
    items = [("D", 0.05), ("I2", 0.05), (";", 0.01), ("'E", 0.1), ("n", 0.05), ("d", 0.05)]
    doc = {"schema": "diviseme.Utterance.1", "alphabet": "espeak",
           "phonemes": [{"symbol": s, "duration": d} for s, d in items]}
    u = read_utterance(write(tmp_path, "the_end.json", json.dumps(doc)))
    assert spans(u) == [("D", 0.0, 0.05), ("I", 0.05, 0.11), ("e", 0.11, 0.21),
                        ("n", 0.21, 0.26), ("d", 0.26, 0.31)]
