"""Every phoneme of the installed eSpeak NG read out of its tables: mnemonic, kind, place, IPA.

``python -m diviseme.speech.espeak_inventory OUT.json`` writes data/espeak_phonemes.json
from the library's own ``phontab`` (the compiled phoneme tables: each phoneme's mnemonic,
type and place flags, and the table it inherits from) and its IPA, asked of eSpeak NG by
speaking the mnemonic as phoneme input (``[[X]]``) in a voice of that table. The file is
regenerated when espeakng-loader brings a new eSpeak NG; tests check it still covers every
phoneme the installed tables hold.
"""

from __future__ import annotations

import ctypes
import json
import struct
import sys
from pathlib import Path

# phoneme.h: PHONEME_TAB is 16 bytes (mnemonic, phflags, program, code, type, start_type,
# end_type, std_length, length_mod); a table header is 4 bytes then a 32-byte name
_ENTRY = struct.Struct("<IIHBBBBBB")
_NAME_BYTES = 32
#: phoneme types that make a sound (phVOWEL .. phNASAL); pauses, stress and virtual
#: phonemes have no shape of their own
KINDS = {2: "vowel", 3: "liquid", 4: "stop", 5: "voiced stop", 6: "fricative",
         7: "voiced fricative", 8: "nasal"}
#: phflags bits 16-19
PLACES = {1: "bilabial", 2: "labiodental", 3: "dental", 4: "alveolar", 5: "retroflex",
          6: "postalveolar", 7: "palatal", 8: "velar", 9: "labial-velar", 10: "uvular",
          11: "pharyngeal", 12: "glottal"}
_PHONEME_INPUT = 0x100  # espeakPHONEMES: [[ ]] in the text is phoneme mnemonics


def read_tables(path: str | Path) -> dict[str, dict]:
    """The tables of a ``phontab`` file: name -> {"includes": parent or None, "phonemes":
    {mnemonic: {"kind", "place"}}} (sounding phonemes only, as the table itself defines)."""
    data = Path(path).read_bytes()
    count, offset = data[0], 4
    names: list[str] = []
    tables: dict[str, dict] = {}
    for _ in range(count):
        n, includes = data[offset], data[offset + 1]
        offset += 4
        name = data[offset:offset + _NAME_BYTES].split(b"\0", 1)[0].decode("ascii")
        offset += _NAME_BYTES
        own: dict[str, dict] = {}
        for _k in range(n):
            mnemonic, flags, _prog, _code, kind, *_rest = _ENTRY.unpack_from(data, offset)
            offset += _ENTRY.size
            text = mnemonic.to_bytes(4, "little").split(b"\0", 1)[0].decode("latin-1")
            if text and kind in KINDS:
                entry = {"kind": KINDS[kind]}
                place = PLACES.get((flags >> 16) & 0xF)
                if place:
                    entry["place"] = place
                own[text] = entry
        parent = names[includes - 1] if 0 < includes <= len(names) and names else None
        tables[name] = {"includes": parent if parent != name else None, "phonemes": own}
        names.append(name)
    return tables


def voice_tables(data_dir: Path, tables: dict) -> dict[str, str]:
    """Voice file identifier (``roa/fr``) -> the phoneme table it speaks with: its
    ``phonemes`` line, else its first language code (or that code's language part)."""
    found: dict[str, str] = {}
    root = data_dir / "lang"
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        chosen, languages = None, []
        for line in path.read_text("utf-8", "replace").splitlines():
            words = line.split()
            if len(words) >= 2 and words[0] == "phonemes":
                chosen = words[1]
            elif len(words) >= 2 and words[0] == "language":
                languages.append(words[1])
        if chosen is None:
            for code in languages:
                for candidate in (code, code.split("-")[0]):
                    if candidate in tables:
                        chosen = candidate
                        break
                if chosen:
                    break
        if chosen in tables:
            found[path.relative_to(root).as_posix()] = chosen
    return found


def _all_phonemes(tables: dict, name: str) -> dict[str, str]:
    """mnemonic -> the table that defines it, for ``name`` and every table it inherits."""
    chain = []
    while name:
        chain.append(name)
        name = tables[name]["includes"]
    out: dict[str, str] = {}
    for table in reversed(chain):
        for mnemonic in tables[table]["phonemes"]:
            out[mnemonic] = table
    return out


def inventory() -> dict:
    """The data file's content, read from the installed eSpeak NG."""
    import espeakng_loader

    from .espeak import _Engine

    data_dir = Path(espeakng_loader.get_data_path())
    tables = read_tables(data_dir / "phontab")
    voices = voice_tables(data_dir, tables)
    engine = _Engine("inventory")
    lib = engine.lib
    # one synthesis with phoneme input on leaves eSpeak NG reading [[ ]] in TextToPhonemes
    on = b"[[a]]"
    lib.espeak_Synth(on, len(on) + 1, 0, 1, 0, 1 | _PHONEME_INPUT, None, None)
    ipa: dict[str, dict[str, str]] = {name: {} for name in tables}
    speaker = {}
    for voice, table in sorted(voices.items()):
        speaker.setdefault(table, voice)
    for table, voice in sorted(speaker.items()):
        if lib.espeak_SetVoiceByName(voice.encode()) != 0:
            continue
        for mnemonic, owner in _all_phonemes(tables, table).items():
            if mnemonic in ipa[owner] and owner != table:
                continue  # asked already in a voice of the table that defines it
            if mnemonic not in ipa[owner] or not ipa[owner][mnemonic]:
                ipa[owner][mnemonic] = _ipa(lib, mnemonic)
    engine.close()
    out_tables = {}
    for name, table in tables.items():
        phonemes = {}
        for mnemonic, entry in sorted(table["phonemes"].items()):
            # "" where eSpeak NG writes no IPA (French liaison z2, t2): kind and place then
            phonemes[mnemonic] = {**entry, "ipa": ipa[name].get(mnemonic, "")}
        out_tables[name] = {"includes": table["includes"], "phonemes": phonemes}
    return {
        "schema": "diviseme.EspeakPhonemes.1",
        "description": (
            "Every sounding phoneme of eSpeak NG's compiled tables (phontab): per table, the "
            "phonemes it defines (it inherits the rest from 'includes'), each with eSpeak's "
            "kind and place of articulation and the IPA eSpeak NG writes for it (empty where "
            "it writes none, as for the French liaison consonants z2 and t2); 'voices' "
            "gives the table each voice file speaks with. Generated by python -m "
            "diviseme.speech.espeak_inventory from the installed espeakng-loader."),
        "espeakng_loader": _loader_version(),
        "tables": out_tables,
        "voices": voices,
    }


def _ipa(lib, mnemonic: str) -> str:
    text = f"[[{mnemonic}]]".encode("latin-1")
    buf = ctypes.create_string_buffer(text)
    pointer = ctypes.c_void_p(ctypes.addressof(buf))
    parts = []
    while pointer.value:
        chunk = lib.espeak_TextToPhonemes(ctypes.byref(pointer), 1, 0x02)  # IPA, UTF-8
        if chunk:
            parts.append(chunk.decode("utf-8", "replace"))
    return "".join(parts).strip()


def _loader_version() -> str:
    from importlib.metadata import version

    return version("espeakng-loader")


def main(argv: list[str] | None = None) -> int:
    from ..atomic import write_text

    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m diviseme.speech.espeak_inventory OUT.json", file=sys.stderr)
        return 2
    write_text(argv[0], dumps(inventory()))
    return 0


def dumps(data: dict) -> str:
    """The file's text: one line a table and a voice, so a new eSpeak NG diffs by table."""
    def line(value) -> str:
        return json.dumps(value, ensure_ascii=False, separators=(",", ":"))

    head = {k: v for k, v in data.items() if k not in ("tables", "voices")}
    lines = ["{"] + [f" {line(k)}: {line(v)}," for k, v in head.items()]
    tables = [f"  {line(k)}: {line(v)}" for k, v in data["tables"].items()]
    voices = [f"  {line(k)}: {line(v)}" for k, v in data["voices"].items()]
    lines += [' "tables": {', ",\n".join(tables), " },", ' "voices": {', ",\n".join(voices),
              " }", "}"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
