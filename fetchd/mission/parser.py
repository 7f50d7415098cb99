"""The offline command parser: a transcript to a validated :class:`~.command.Command`, by rules.

Why rules and not a grammar match: the words arrive from a recogniser (which
returns a best partial path when a grammar's end is not reached, and writes
"to", "too" or "two" for the same sound) or are typed, and people phrase a
fetch in more ways than any list holds ("could you grab me the apple please",
"give alice the remote", "drop the bottle into the banana bin"). The parser
therefore finds the *parts* of a command wherever they are — a destination
(tag, bin, person, home), then the object — and refuses, with one of the
:class:`~.command.ErrorCode` codes and what is allowed, whatever it cannot pin
to exactly one thing the robot knows.

Order matters and is the point of the design: tag references and bin names
are taken first (the "banana" of "the banana bin" is not the object), then
known people, then objects; what is left decides whether an unknown name or
bin was meant ("to zed", "into the red box").
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Protocol

from ..textsafe import safe_repr
from .command import Command, Destination, ErrorCode, ParseError
from .vocabulary import TAG_WORDS, VERBS, Vocabulary, normalise, read_number

#: below this confidence (where a recogniser reports one) a transcript is refused
DEFAULT_MIN_CONFIDENCE = 0.5

_ARTICLES = ("the", "a", "an", "my", "your", "our", "that", "this", "some", "those", "these")
#: words that never name a person or a bin
_STOP = set(_ARTICLES) | {
    "please", "could", "can", "would", "will", "you", "kindly", "now", "quickly", "robot", "hey",
    "it", "them", "him", "her", "us", "me", "up", "over", "there", "here", "home", "back", "and",
    "then", "again", "thanks", "thank", "to", "too", "two", "for", "four", "in", "into", "inside",
    "on", "onto", "at", "of", "with", "from", "off", "i", "want", "need", "like", "go",
    "number", "right", "away", "just", "also", "let", "lets", "s",
}
_TO = ("to", "too", "two")            # one sound, three spellings
_FOR = ("for", "four")
_INTO = ("in", "into", "inside", "onto", "on")
_LOCATION = ("from", "on", "off", "near", "beside", "by", "under", "behind", "next", "in", "at")
_BIN_WORDS = ("bin", "box", "basket", "bucket", "crate", "container", "tray")
_PLACING = ("put", "drop", "place", "throw", "toss", "dump", "leave")
#: verbs after which a name is the recipient: "give alice the remote"
_DATIVE = ("give", "hand", "bring", "get", "pass", "fetch", "take", "grab", "carry")
#: the first word of each verb ("pick" of "pick up")
_VERB_WORDS = frozenset(v.split()[0] for v in VERBS)


class CommandParser(Protocol):
    """A parser backend: the offline rules here, or Gemini (:mod:`.gemini`)."""

    name: str

    def parse(self, text: str, confidence: float | None = None) -> Command:
        """The validated command ``text`` says, or :class:`ParseError`."""


def check_transcript(text: str, confidence: float | None, min_confidence: float) -> str:
    """``text`` stripped, or ParseError EMPTY_TRANSCRIPT / LOW_CONFIDENCE (shared by every parser)."""
    if not isinstance(text, str) or not text.strip():
        raise ParseError(ErrorCode.EMPTY_TRANSCRIPT, "I heard nothing: say a command such as "
                         "'bring me the banana' or 'put the cup in the banana bin'", "")
    clean = " ".join(text.split())
    if confidence is not None and confidence < min_confidence:
        raise ParseError(ErrorCode.LOW_CONFIDENCE, f"I am not sure I heard {safe_repr(clean)} right "
                         f"(confidence {confidence:.2f}, below {min_confidence:.2f}): please say it again",
                         clean)
    return clean


@dataclass
class _Found:
    """One destination mention: what it names and where (first token index)."""

    dest: Destination | None
    at: int
    error: ParseError | None = None


class RuleParser:
    """The default, offline parser: rules over the words, validated against a :class:`Vocabulary`."""

    name = "rules"

    def __init__(self, vocab: Vocabulary, min_confidence: float = DEFAULT_MIN_CONFIDENCE) -> None:
        if not 0.0 <= min_confidence <= 1.0:
            raise ValueError(f"min_confidence must be in [0, 1], got {min_confidence!r}")
        self.vocab = vocab
        self.min_confidence = min_confidence
        self._people = sorted(((normalise(p).split(), p) for p in vocab.people), key=lambda x: -len(x[0]))
        self._bins = sorted(((normalise(b.name).split(), b) for b in vocab.bins), key=lambda x: -len(x[0]))

    def parse(self, text: str, confidence: float | None = None) -> Command:
        clean = check_transcript(text, confidence, self.min_confidence)
        try:
            return _Parse(self, clean).run()
        except ParseError as exc:
            if not exc.transcript:
                exc.transcript = clean
            raise


def tokens(text: str) -> list[str]:
    """Lower-case words: punctuation dropped, "tag:2"/"tag#2" split, possessive "'s" removed."""
    t = normalise(text)
    t = re.sub(r"(tag|marker)\s*[:#]\s*(\d)", r"\1 \2", t)
    t = re.sub(r"(\w)'s\b", r"\1", t)
    t = re.sub(r"[^\w#\s]", " ", t)
    return t.split()


class _Parse:
    """One parse: the words, which of them are used up, and what was found."""

    def __init__(self, parser: RuleParser, text: str) -> None:
        self.p = parser
        self.v = parser.vocab
        self.text = text
        self.w = tokens(text)
        self.used = [False] * len(self.w)
        self.found: list[_Found] = []
        self.verb = next((w for w in self.w if w in _VERB_WORDS), "")

    # -- helpers ---------------------------------------------------------------------------------
    def _match(self, phrase: list[str], start: int) -> bool:
        end = start + len(phrase)
        return end <= len(self.w) and self.w[start:end] == phrase and not any(self.used[start:end])

    def _use(self, start: int, n: int) -> None:
        for i in range(start, start + n):
            self.used[i] = True

    def _prev(self, i: int, skip=_ARTICLES) -> int:
        """Index of the word before ``i``, skipping articles (-1 if none)."""
        j = i - 1
        while j >= 0 and self.w[j] in skip:
            j -= 1
        return j

    def _object_at(self, i: int) -> tuple[str, int] | None:
        """The object class named by the words starting at ``i`` (longest phrase first) and its length."""
        for n in (3, 2, 1):
            if i + n <= len(self.w) and not any(self.used[i:i + n]):
                cls = self.v.object_class(" ".join(self.w[i:i + n]))
                if cls is not None:
                    return cls, n
        return None

    # -- the passes ------------------------------------------------------------------------------
    def run(self) -> Command:
        self._tags()
        self._named_bins()
        self._people()
        self._generic_bins()
        obj = self._object()
        self._unknown_names()
        dest = self._destination()
        return Command.fetch(obj, dest).validate(self.v)

    def _tags(self) -> None:
        """ "tag two", "marker 3", "april tag twelve", "bin number 4", "bin two" → a tag id."""
        i = 0
        while i < len(self.w):
            w = self.w[i]
            start = i
            if w == "april" and i + 1 < len(self.w) and self.w[i + 1] == "tag":
                i += 1
            if self.w[i] in TAG_WORDS or (self.w[i] in _BIN_WORDS and self._number_follows(i, strict=True)):
                j = i + 1
                if j < len(self.w) and self.w[j] == "number":
                    j += 1
                strict = self.w[i] in _BIN_WORDS
                num = read_number(self.w, j, homophones=not strict)
                if num is None:
                    if self.w[i] in TAG_WORDS:
                        self.found.append(_Found(None, start, ParseError(
                            ErrorCode.BAD_TAG, f"I heard {safe_repr(self.w[i])} but no tag number: say, for "
                            f"example, 'tag two' or 'marker 3'; bins: {self.v.describe_bins()}")))
                        self._use(start, i + 1 - start)
                    i += 1
                    continue
                value, n = num
                self._use(start, j + n - start)
                if not self.v.tag_id_valid(value):
                    self.found.append(_Found(None, start, ParseError(
                        ErrorCode.BAD_TAG, f"there is no tag {value}: tag ids run from 0 to "
                        f"{self.v.tag_limit - 1}")))
                else:
                    b = self.v.bin_with_id(value)
                    self.found.append(_Found(Destination.tag(value, b.name if b else None), start))
                i = j + n
                continue
            i = start + 1

    def _number_follows(self, i: int, strict: bool) -> bool:
        j = i + 1
        if j < len(self.w) and self.w[j] == "number":
            j += 1
        return read_number(self.w, j, homophones=not strict) is not None

    def _named_bins(self) -> None:
        for phrase, b in self.p._bins:
            for i in range(len(self.w)):
                if self._match(phrase, i):
                    self._use(i, len(phrase))
                    # "the banana bin" said for a bin named "banana": the bin word goes with it
                    if i + len(phrase) < len(self.w) and self.w[i + len(phrase)] in _BIN_WORDS:
                        self._use(i + len(phrase), 1)
                    self.found.append(_Found(Destination.tag(b.id, b.name), i))

    def _people(self) -> None:
        for phrase, who in self.p._people:
            for i in range(len(self.w)):
                if self._match(phrase, i):
                    self._use(i, len(phrase))
                    self.found.append(_Found(Destination.person(who), i))

    def _generic_bins(self) -> None:
        """A bin word not yet explained: "the bin" (fine if there is one bin) or "the red box" (unknown)."""
        for i, w in enumerate(self.w):
            if self.used[i] or w not in _BIN_WORDS:
                continue
            self._use(i, 1)
            # its modifiers: the words back to an article, preposition or used word
            j = i - 1
            while j >= 0 and not self.used[j] and self.w[j] not in _STOP and self.w[j] not in _VERB_WORDS:
                j -= 1
            name = " ".join(self.w[j + 1:i + 1])
            self._use(j + 1, i - j - 1)
            if j + 1 == i and len(self.v.bins) == 1:
                b = self.v.bins[0]
                self.found.append(_Found(Destination.tag(b.id, b.name), i))
            else:
                why = f"which {name}?" if j + 1 == i else f"there is no {name}."
                self.found.append(_Found(None, i, ParseError(
                    ErrorCode.UNKNOWN_BIN, f"I heard {safe_repr(name)}: {why} Bins: {self.v.describe_bins()}")))

    def _object(self) -> str:
        mentions: list[tuple[str, int, bool]] = []   # class, index, is a location ("from the chair")
        i = 0
        while i < len(self.w):
            hit = self._object_at(i) if not self.used[i] else None
            if hit is None:
                i += 1
                continue
            cls, n = hit
            mentions.append((cls, i, self._role(i)))
            self._use(i, n)
            i += n
        things = [m for m in mentions if m[2] == "thing"]
        if things:
            # "into the sink", "to the chair": a place the robot has no tag for
            for cls, at, role in mentions:
                if role == "place":
                    self.found.append(_Found(None, at, ParseError(
                        ErrorCode.UNKNOWN_BIN, f"I cannot put things in or on a {cls}; "
                        f"bins: {self.v.describe_bins()}")))
        else:
            things = mentions
        classes = list(dict.fromkeys(m[0] for m in things))
        if not classes:
            raise ParseError(ErrorCode.NO_OBJECT, f"I heard no object in {safe_repr(self.text)}; "
                             f"I can fetch: {self.v.describe_objects()}")
        if len(classes) > 1:
            raise ParseError(ErrorCode.AMBIGUOUS_OBJECT, f"I heard more than one object ({', '.join(classes)}): "
                             "ask for one at a time")
        return classes[0]

    def _role(self, i: int) -> str:
        """What the object word at ``i`` is: the ``thing`` to fetch, a ``place`` to put it, a ``location``."""
        prev = self._prev(i)
        if prev < 0:
            return "thing"
        p = self.w[prev]
        if p in ("into", "inside", "onto") or (p in ("in", "on") and self.verb in _PLACING) \
                or (p in _TO and prev < i - 1):
            return "place"
        return "location" if p in _LOCATION else "thing"

    def _unknown_names(self) -> None:
        """Names and places left over: "to zed" (a person), "to the garage" / "into the sink" (a bin)."""
        for i, w in enumerate(self.w):
            if self.used[i] or i + 1 >= len(self.w):
                continue
            nxt = i + 1
            article = self.w[nxt] in _ARTICLES
            if article:
                nxt += 1
            if nxt >= len(self.w) or self.used[nxt] or self.w[nxt] in _STOP or self.w[nxt] in _VERB_WORDS:
                continue
            word = self.w[nxt]
            placing = w in _INTO and (self.verb in _PLACING or w in ("into", "inside", "onto"))
            if (w in _TO and article) or placing:
                self._use(nxt, 1)
                self.found.append(_Found(None, i, ParseError(
                    ErrorCode.UNKNOWN_BIN, f"I do not know a place called {safe_repr(word)}; "
                    f"bins: {self.v.describe_bins()}")))
            elif (w in _TO or w in _FOR) and not article:
                self._use(nxt, 1)
                self.found.append(_Found(None, i, _unknown_person(word, self.v)))
            elif w in _DATIVE and not article and nxt + 1 < len(self.w) and self.w[nxt + 1] in _ARTICLES:
                # "give zed the remote"
                self._use(nxt, 1)
                self.found.append(_Found(None, i, _unknown_person(word, self.v)))

    def _destination(self) -> Destination:
        known = list(dict.fromkeys(f.dest for f in self.found if f.dest is not None))
        if len(known) > 1:
            raise ParseError(ErrorCode.AMBIGUOUS_DESTINATION, "I heard more than one destination ("
                             + ", ".join(d.describe() for d in known) + "): name one")
        errors = [f.error for f in self.found if f.error is not None]
        if known:
            # a bad tag beside a good destination is still a bad tag; a stray word is not
            bad_tag = [e for e in errors if e.code is ErrorCode.BAD_TAG]
            if bad_tag:
                raise bad_tag[0]
            return known[0]
        if errors:
            raise errors[0]
        # a command cut off at its destination ("bring the banana to"): the recogniser's partial path
        if self.w and self.w[-1] in _TO + _FOR + _INTO and not self.used[-1]:
            raise ParseError(ErrorCode.LOW_CONFIDENCE, f"{safe_repr(self.text)} stops at "
                             f"{safe_repr(self.w[-1])}: say where the object should go")
        return Destination.home()


def _unknown_person(word: str, vocab: Vocabulary) -> ParseError:
    return ParseError(ErrorCode.UNKNOWN_PERSON, f"I do not know anyone called {safe_repr(word)}; "
                      f"I know: {vocab.describe_people()}")


