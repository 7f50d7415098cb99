"""What the robot can be asked for, and the words people use to ask.

A command is only worth accepting if the robot can carry it out: the object
must be a class the detector knows *and* small enough for the gripper, the
person must be enrolled in the face set, the bin must be a tag destination.
:class:`Vocabulary` holds exactly that knowledge, built once from the config
and the face set (:meth:`Vocabulary.from_config`), and is the one thing the
offline parser, the Gemini parser, the JSGF grammar and the command's own
validation consult — so the recogniser cannot be taught a word the parser
refuses, nor the parser accept a name the mission cannot find.

The lexicon (verbs, synonyms, number words) lives here too, beside the names it
maps onto, because the grammar generator and the parser must agree on it word
for word.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

from ..perception.coco import COCO_NAMES

#: COCO classes the gripper can take (≤ 8 cm across where grasped, ≤ 0.5 kg; cup and bowl by
#: the rim only): /work/shared/notes/voice-grasp.md
GRASPABLE_COCO = ("banana", "apple", "orange", "carrot", "donut", "hot dog", "broccoli", "mouse",
                  "remote", "toothbrush", "scissors", "teddy bear", "sports ball", "bottle",
                  "cell phone", "cup", "bowl")

#: words people say for a class, mapped to the class (only used when the class is known)
SYNONYMS: Mapping[str, str] = {
    "mug": "cup", "glass": "cup", "beaker": "cup",
    "ball": "sports ball", "tennis ball": "sports ball", "football": "sports ball",
    "phone": "cell phone", "cellphone": "cell phone", "mobile": "cell phone",
    "mobile phone": "cell phone", "smartphone": "cell phone", "telephone": "cell phone",
    "teddy": "teddy bear", "teddy bear": "teddy bear", "bear": "teddy bear", "plush": "teddy bear",
    "doughnut": "donut", "hotdog": "hot dog", "sausage": "hot dog",
    "remote control": "remote", "controller": "remote", "tv remote": "remote",
    "computer mouse": "mouse",
    "water bottle": "bottle", "flask": "bottle",
    "tooth brush": "toothbrush",
    "scissor": "scissors",
}

#: the verbs of a fetch; all mean the same action (the destination says where it ends)
VERBS = ("bring", "fetch", "get", "grab", "take", "carry", "deliver", "hand", "give", "put",
         "drop", "place", "pick up", "pass", "find")

#: words that mean "where the command was given"
HOME_WORDS = ("me", "back", "home", "here", "over here")

#: a spoken tag reference starts with one of these ("tag two", "marker 3", "bin number 4")
TAG_WORDS = ("tag", "marker", "april tag", "apriltag")

UNITS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
         "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen",
         "eighteen", "nineteen")
TENS = ("", "", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety")
#: words a recogniser writes for a number word after "tag"/"marker" (to/too/two, for/four, ...)
NUMBER_HOMOPHONES: Mapping[str, int] = {"oh": 0, "o": 0, "won": 1, "to": 2, "too": 2,
                                        "for": 4, "fore": 4, "ate": 8}

#: the COCO class "person" is never an object to fetch; people are destinations
_NOT_OBJECTS = ("person",)


def normalise(text: str) -> str:
    """Lower case, ``_``/``-`` as spaces, one space between words (as perception compares names)."""
    return re.sub(r"\s+", " ", re.sub(r"[_\-]+", " ", str(text))).strip().lower()


def spell_number(n: int) -> str:
    """``n`` (0–999) in words as a recogniser writes them: 42 → "forty two", 105 → "one hundred five"."""
    if not isinstance(n, int) or isinstance(n, bool) or not 0 <= n <= 999:
        raise ValueError(f"can spell whole numbers 0–999, got {n!r}")
    if n < 20:
        return UNITS[n]
    if n < 100:
        tens, unit = divmod(n, 10)
        return TENS[tens] + (f" {UNITS[unit]}" if unit else "")
    hundreds, rest = divmod(n, 100)
    return f"{UNITS[hundreds]} hundred" + (f" {spell_number(rest)}" if rest else "")


def read_number(words: list[str], start: int, *, homophones: bool = True) -> tuple[int, int] | None:
    """The number spoken at ``words[start:]`` as ``(value, words used)``, or None.

    Digits ("3", "#3") and words ("three", "twenty one", "one hundred five",
    "two five" read digit by digit as 25); with ``homophones``, also what a
    recogniser writes for a lone number word ("to", "too", "for", "won").
    """
    if start >= len(words):
        return None
    w = words[start].lstrip("#")
    if w.isdigit():
        return int(w), 1
    values: list[int] = []
    i = start
    while i < len(words):
        v = _number_word(words[i], homophones and i == start)
        if v is None:
            break
        values.append(v)
        i += 1
    if not values:
        return None
    return _compose(values)


def _compose(vals: list[int]) -> tuple[int, int] | None:
    """``(value, words used)`` of number-word values: "one hundred five", "forty two", "two five"."""
    if vals[0] == 100:
        return None
    if len(vals) >= 2 and vals[0] < 10 and vals[1] == 100:
        rest, used = _below_hundred(vals[2:])
        return vals[0] * 100 + rest, 2 + used
    run = 0
    while run < len(vals) and vals[run] < 10:
        run += 1
    if run >= 2:   # digit by digit, as people read a code: "two five" is 25
        return int("".join(str(v) for v in vals[:run])), run
    value, used = _below_hundred(vals)
    return (value, used) if used else None


def _below_hundred(vals: list[int]) -> tuple[int, int]:
    if not vals or vals[0] >= 100:
        return 0, 0
    v = vals[0]
    if v >= 20 and len(vals) > 1 and 0 < vals[1] < 10:
        return v + vals[1], 2
    return v, 1


def _number_word(word: str, homophone: bool) -> int | None:
    if word in UNITS:
        return UNITS.index(word)
    if word in TENS and word:
        return TENS.index(word) * 10
    if word == "hundred":
        return 100
    if homophone and word in NUMBER_HOMOPHONES:
        return NUMBER_HOMOPHONES[word]
    return None


@dataclass(frozen=True)
class TagBin:
    """A tag destination: the AprilTag ``id`` and the ``name`` people call the bin by."""

    id: int
    name: str


@dataclass(frozen=True)
class Vocabulary:
    """The objects, people and bins the robot knows, plus the synonyms that reach them.

    ``objects`` are the classes the robot will fetch (detector classes that are
    graspable); ``classes`` all the detector knows (to tell "not graspable"
    from "never heard of it"); ``people`` the enrolled names; ``bins`` the tag
    destinations; ``tag_limit`` how many tag ids the tag family has (ids below
    it are valid destinations even without a name).
    """

    objects: tuple[str, ...]
    classes: tuple[str, ...] = COCO_NAMES
    people: tuple[str, ...] = ()
    bins: tuple[TagBin, ...] = ()
    tag_limit: int = 587
    synonyms: Mapping[str, str] = field(default_factory=lambda: dict(SYNONYMS))

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", tuple(normalise(o) for o in self.objects))
        object.__setattr__(self, "classes", tuple(normalise(c) for c in self.classes))
        object.__setattr__(self, "people", tuple(" ".join(p.split()) for p in self.people))
        object.__setattr__(self, "bins", tuple(TagBin(int(b.id), " ".join(b.name.split()))
                                               for b in self.bins))
        unknown = [o for o in self.objects if o not in self.classes]
        if unknown:
            raise ValueError(f"graspable objects {unknown} are not detector classes")
        known = set(self.classes)
        object.__setattr__(self, "synonyms", {normalise(k): normalise(v)
                                              for k, v in self.synonyms.items()
                                              if normalise(v) in known})

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_config(cls, config: Mapping[str, Any], face_names: Iterable[str] = (),
                    class_names: Iterable[str] | None = None) -> "Vocabulary":
        """From a whole validated config (``[tags]``), the face set's names and the detector's classes.

        ``class_names`` defaults to COCO (the detector's fallback names); the
        graspable objects are those of :data:`GRASPABLE_COCO` the detector has.
        """
        from .. import settings
        from ..perception.tags import FAMILY_SIZES
        tags = settings.section(config, "tags")
        classes = tuple(class_names) if class_names is not None else COCO_NAMES
        norm = {normalise(c) for c in classes}
        objects = tuple(o for o in GRASPABLE_COCO if o in norm)
        bins = tuple(TagBin(int(d["id"]), str(d["name"])) for d in tags.destinations)
        return cls(objects=objects, classes=classes, people=tuple(sorted(set(face_names))),
                   bins=bins, tag_limit=FAMILY_SIZES.get(tags.family, 1 << 16))

    # -- look-ups ------------------------------------------------------------------------------
    def object_class(self, phrase: str) -> str | None:
        """The detector class ``phrase`` names (a class, a synonym or a plural of one), or None."""
        key = normalise(phrase)
        found: list[str] = []
        for cand in _singulars(key):
            if cand in self.classes and cand not in _NOT_OBJECTS:
                found.append(cand)
            if cand in self.synonyms:
                found.append(self.synonyms[cand])
        if key in _NOT_OBJECTS or key in ("people", "persons"):
            found.append("person")
        # in a home "bear" is the teddy, not the animal: a graspable reading wins
        return next((c for c in found if c in self.objects), found[0] if found else None)

    def is_graspable(self, cls_name: str) -> bool:
        return normalise(cls_name) in self.objects

    def person(self, name: str) -> str | None:
        """The enrolled spelling of ``name`` (case and spacing ignored), or None."""
        key = normalise(name)
        for p in self.people:
            if normalise(p) == key:
                return p
        return None

    def bin_named(self, name: str) -> TagBin | None:
        """The bin called ``name`` (a leading "the" and case ignored), or None."""
        key = normalise(name)
        key = key[4:] if key.startswith("the ") else key
        for b in self.bins:
            if normalise(b.name) == key:
                return b
        return None

    def bin_with_id(self, tag_id: int) -> TagBin | None:
        return next((b for b in self.bins if b.id == tag_id), None)

    def tag_id_valid(self, tag_id: int) -> bool:
        return isinstance(tag_id, int) and not isinstance(tag_id, bool) and 0 <= tag_id < self.tag_limit

    # -- phrases for messages and grammars -----------------------------------------------------
    def object_phrases(self) -> dict[str, str]:
        """Every phrase that names a graspable object (classes and synonyms) → its class."""
        out = {o: o for o in self.objects}
        out.update({s: c for s, c in self.synonyms.items() if c in self.objects})
        return out

    def describe_objects(self) -> str:
        return ", ".join(self.objects) or "nothing (no graspable class is known to the detector)"

    def describe_people(self) -> str:
        return ", ".join(self.people) or "nobody yet (enrol people with `fetchctl faces add NAME PHOTO`)"

    def describe_bins(self) -> str:
        named = ", ".join(f"the {b.name} (tag {b.id})" for b in self.bins)
        return (named + "; " if named else "") + f"or any tag by number, 'tag 0' to 'tag {self.tag_limit - 1}'"


def _singulars(key: str) -> list[str]:
    out = [key]
    if key.endswith("ies"):
        out.append(key[:-3] + "y")
    if key.endswith("es"):
        out.append(key[:-2])
    if key.endswith("s"):
        out.append(key[:-1])
    return out
