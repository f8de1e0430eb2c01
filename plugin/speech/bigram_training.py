"""Train the phone bigram that audio-only sync decodes with, from PocketSphinx's own data.

The pronunciations are PocketSphinx's CMU dictionary (``model/en-us/cmudict-en-us.dict``)
and each word is weighted by how often it is said, taken from the unigram probabilities of
PocketSphinx's US English word model (``model/en-us/en-us.lm.bin``), so "the" counts as
often as it is spoken rather than once among 130,000 entries. Phone pairs are counted inside
words and across word boundaries (the last phone of one word, an optional pause, the first
of the next), sentences open and close with a pause, and the bigram is smoothed with the
unigram. The result is written as an ARPA text file.

usage: python -m diviseme.speech.bigram_training [-o plugin/data/phone-bigram.arpa]
"""

from __future__ import annotations

import argparse
import math
import os
import re
from collections import defaultdict
from pathlib import Path

#: share of word boundaries with a pause between the words (phrase breaks in read speech)
PAUSE_BETWEEN_WORDS = 0.15
#: words in a sentence, for how often <s> and </s> follow and precede a pause
WORDS_PER_SENTENCE = 10.0
#: weight of the unigram in each phone's next-phone distribution (unseen pairs stay possible)
UNIGRAM_SHARE = 0.02
#: log10 of the base PocketSphinx reports probabilities in (1.0001)
_LOG10_BASE = math.log10(1.0001)
SIL, BOS, EOS = "SIL", "<s>", "</s>"


def word_weights(model_dir: str) -> dict[str, float]:
    """Each dictionary word's share of spoken words (from the word model's unigrams)."""
    import pocketsphinx

    lm = pocketsphinx.NGramModel(pocketsphinx.Config(), pocketsphinx.LogMath(),
                                 os.path.join(model_dir, "en-us.lm.bin"))
    weights = {}
    for word in _dictionary(model_dir):
        score = lm.prob([word])
        if score > -400000:  # unknown words come back near -5e8
            weights[word] = 10.0 ** (score * _LOG10_BASE)
    total = sum(weights.values())
    return {w: v / total for w, v in weights.items()}


def _dictionary(model_dir: str) -> dict[str, list[list[str]]]:
    out: dict[str, list[list[str]]] = defaultdict(list)
    with open(os.path.join(model_dir, "cmudict-en-us.dict"), encoding="utf-8") as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 2:
                out[re.sub(r"\(\d+\)$", "", parts[0])].append(parts[1:])
    return out


def count_pairs(model_dir: str) -> dict[tuple[str, str], float]:
    """Expected phone-pair counts per spoken word."""
    weights = word_weights(model_dir)
    pron = _dictionary(model_dir)
    pairs: dict[tuple[str, str], float] = defaultdict(float)
    first: dict[str, float] = defaultdict(float)
    last: dict[str, float] = defaultdict(float)
    for word, weight in weights.items():
        variants = pron[word]
        for phones in variants:
            share = weight / len(variants)
            for a, b in zip(phones, phones[1:]):
                pairs[a, b] += share
            first[phones[0]] += share
            last[phones[-1]] += share
    sentence = 1.0 / WORDS_PER_SENTENCE
    for a, pa in last.items():
        for b, pb in first.items():
            pairs[a, b] += (1 - PAUSE_BETWEEN_WORDS - sentence) * pa * pb
        pairs[a, SIL] += (PAUSE_BETWEEN_WORDS + sentence) * pa
    for b, pb in first.items():
        pairs[SIL, b] += (PAUSE_BETWEEN_WORDS + sentence) * pb
    pairs[BOS, SIL] += sentence
    pairs[SIL, EOS] += sentence
    return pairs


def bigram(pairs: dict[tuple[str, str], float]):
    """(unigram log10 probabilities, bigram log10 probabilities) smoothed with the unigram."""
    unigram: dict[str, float] = defaultdict(float)
    history: dict[str, float] = defaultdict(float)
    for (a, b), c in pairs.items():
        unigram[b] += c
        history[a] += c
    total = sum(unigram.values())
    uni = {p: c / total for p, c in unigram.items()}
    vocab = sorted(set(uni) | {BOS})
    out = {}
    for a in vocab:
        if a == EOS or history.get(a, 0.0) == 0.0:
            continue
        for b in vocab:
            if b == BOS:
                continue
            p = (1 - UNIGRAM_SHARE) * pairs.get((a, b), 0.0) / history[a] + \
                UNIGRAM_SHARE * uni.get(b, 0.0)
            if p > 0:
                out[a, b] = math.log10(p)
    return {p: math.log10(v) for p, v in uni.items()}, out


def write_arpa(path: str | os.PathLike, unigram: dict, pairs: dict) -> None:
    from ..atomic import write_text

    words = sorted(set(unigram) | {BOS})
    lines = ["\\data\\", f"ngram 1={len(words)}", f"ngram 2={len(pairs)}", "", "\\1-grams:"]
    for w in words:
        # every pair is listed, so the back-off weight is never used
        lines.append(f"{unigram.get(w, -99.0):.4f}\t{w}\t0.0000" if w != EOS
                     else f"{unigram[w]:.4f}\t{w}")
    lines += ["", "\\2-grams:"]
    lines += [f"{lp:.4f}\t{a} {b}" for (a, b), lp in sorted(pairs.items())]
    lines += ["", "\\end\\", ""]
    write_text(path, "\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    import pocketsphinx

    here = Path(__file__).resolve().parent.parent / "data" / "phone-bigram.arpa"
    parser = argparse.ArgumentParser(prog="python -m diviseme.speech.bigram_training",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output", default=str(here))
    args = parser.parse_args(argv)
    model_dir = os.path.join(pocketsphinx.get_model_path(), "en-us")
    unigram, pairs = bigram(count_pairs(model_dir))
    write_arpa(args.output, unigram, pairs)
    print(f"wrote {args.output}: {len(unigram)} phones, {len(pairs)} pairs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
