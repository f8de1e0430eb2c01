"""French's eSpeak NG table without /u/, as a data file made for an older eSpeak NG might hold it.

The English table lacks the mnemonic too, so French 'u reaches ``build`` unknown: the way
an unknown phoneme still comes now that every phoneme of the installed tables is mapped.
"""

from __future__ import annotations


def without_french_u(monkeypatch) -> None:
    from diviseme import phone_features

    real = phone_features.table_phonemes

    def lacking(table):
        return {k: v for k, v in real(table).items() if k != "u"}

    monkeypatch.setattr(phone_features, "table_phonemes", lacking)
    phone_features.mnemonic_mapper.cache_clear()


def restore(monkeypatch) -> None:
    from diviseme import phone_features

    monkeypatch.undo()
    phone_features.mnemonic_mapper.cache_clear()
