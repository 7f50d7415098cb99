"""The offline recogniser's JSGF grammar, generated from what the robot can actually do.

Why a grammar: with pocketsphinx's general language model, 0–15 of 30
synthetic commands come out right; constrained to the sentences a fetch can
be, 29–30 do (/work/shared/notes/voice-grasp.md). The grammar is made at
start-up from the :class:`~fetchd.mission.vocabulary.Vocabulary` — graspable
classes and their synonyms, enrolled names, tag destinations, tag numbers and
home — with the same verbs the rule parser reads, so the recogniser only ever
hears sentences the parser can turn into a command (and the parser still
validates, since a recogniser may return a partial path).

A phrase with a word the pronunciation dictionary lacks cannot be in the
grammar (the decoder would refuse it): ``known`` decides, and the phrases left
out are returned so the daemon can say which names can only be typed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable, Iterable

from ..mission.vocabulary import HOME_WORDS, VERBS, Vocabulary, normalise, spell_number

_POLITE = ("please", "could you", "could you please", "can you", "can you please", "would you",
           "would you please", "robot", "hey robot")
_ARTICLES = ("the", "a", "my")
#: the synonyms the recogniser listens for; the parser knows more (typed text), but every extra
#: alternative is one more way to mishear ("an mouse", "mobile" for "mug")
SPOKEN_SYNONYMS = ("mug", "ball", "tennis ball", "phone", "teddy", "remote control")


@dataclass(frozen=True)
class Grammar:
    """JSGF ``text`` plus the ``words`` it uses and the ``dropped`` phrases no dictionary word spells."""

    text: str
    words: frozenset[str]
    dropped: tuple[str, ...]


def _phrase(text: str) -> str:
    """A phrase as grammar tokens: lower case, letters, digits and apostrophes only."""
    return " ".join(re.sub(r"[^a-z0-9' ]+", " ", normalise(text)).split())


def _alts(phrases: Iterable[str]) -> str:
    return " | ".join(dict.fromkeys(phrases))


def build_grammar(vocab: Vocabulary, known: Callable[[str], bool] = lambda w: True,
                  max_tag_number: int = 20) -> Grammar:
    """The command grammar for ``vocab``; phrases with a word ``known`` rejects are left out."""
    dropped: list[str] = []

    def keep(phrases: Iterable[str]) -> list[str]:
        out = []
        for p in phrases:
            toks = _phrase(p)
            if toks and all(known(w) for w in toks.split()):
                out.append(toks)
            elif toks:
                dropped.append(toks)
        return out

    objects = keep(sorted(p for p in vocab.object_phrases() if p in vocab.objects or p in SPOKEN_SYNONYMS))
    # plurals of the class names only ("bananas"), where the dictionary has them; a missing
    # plural is no loss (the singular stays), so it is not reported as dropped
    plurals = [p for p in (_phrase(_plural(o)) for o in vocab.objects)
               if p not in objects and all(known(w) for w in p.split())]
    people = keep(vocab.people)
    bins = keep(b.name for b in vocab.bins)
    ids = sorted(set(range(min(max_tag_number, vocab.tag_limit - 1) + 1)) | {b.id for b in vocab.bins})
    numbers = keep(spell_number(i) for i in ids if i <= 999)
    if not objects:
        raise ValueError("no graspable object can be spoken: the grammar would be empty")
    verbs = keep(VERBS)

    rules = [
        "#JSGF V1.0;",
        "grammar fetchd;",
        "public <command> = [<polite>] <request> [please | now | thanks | thank you];",
        f"<polite> = {_alts(_POLITE)};",
        f"<verb> = {_alts(verbs)};",
        f"<object> = [{_alts(_ARTICLES)}] <thing>" + (" | [the | some] <things>;" if plurals else ";"),
        f"<thing> = {_alts(objects)};",
        *([f"<things> = {_alts(plurals)};"] if plurals else []),
        f"<home> = {_alts(HOME_WORDS)} | back here | back to me | to me | over here;",
    ]
    dests = ["<home>", "back home"]
    requests = ["<verb> [me] <object> [<destination>]", "<verb> <object> <home>",
                "pick up <object> [and <verb> it [<destination>]]"]
    if people:
        rules.append(f"<person> = [the] ({_alts(people)});")
        dests += ["(to | for) <person>"]
        requests.append("<verb> <person> <object>")
    if bins:
        rules.append(f"<bin> = {_alts(bins)};")
        dests += ["(in | into | on | onto | to) [the] <bin> [bin]"]
    rules.append(f"<number> = {_alts(numbers)};")
    rules.append("<tag> = (tag | marker | april tag | bin [number] | tag number) <number>;")
    dests += ["[in | into | on | onto | to | at] [the] <tag>"]
    rules.append(f"<destination> = {' | '.join(dests)};")
    rules.append(f"<request> = {' | '.join(requests)};")
    text = "\n".join(rules) + "\n"
    words = frozenset(_strip_rule_names(text).split())
    return Grammar(text, words, tuple(dict.fromkeys(dropped)))


def _plural(phrase: str) -> str:
    words = phrase.split()
    last = words[-1]
    last = last + "es" if last.endswith(("s", "sh", "ch", "x")) else last + "s"
    return " ".join(words[:-1] + [last])


def _strip_rule_names(text: str) -> str:
    body = "\n".join(line.split("=", 1)[1] for line in text.splitlines() if "=" in line)
    return re.sub(r"[\[\]()|;]", " ", re.sub(r"<[^>]+>", " ", body))
