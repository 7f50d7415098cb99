"""The fetch command: one JSON shape for every way a command arrives, checked before anything moves.

Speech through the offline parser, speech through Gemini, ``fetchctl fetch
banana --to alice`` and the socket's ``fetch {object, to}`` all end as a
:class:`Command` — ``{action, object, destination: {kind: home|person|tag,
name|id}}`` — so the mission has one thing to execute and the journal one
thing to record. :meth:`Command.validate` checks it against the robot's
:class:`~.vocabulary.Vocabulary`: a parser (Gemini especially) may produce a
well-formed command for an object the robot cannot grasp or a person nobody
enrolled, and that must be refused with the reason while the person is still
listening, not after minutes of searching.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Mapping

from ..errors import FetchdError
from ..targets import Target, TargetError
from ..textsafe import safe_repr
from .vocabulary import Vocabulary, normalise

#: the actions a command may carry; every verb people use means "fetch" (the destination says
#: whether it ends in a hand, on the floor at home or in a bin)
ACTIONS = ("fetch",)


class ErrorCode(str, enum.Enum):
    """Why a transcript or a command was refused; the values travel in replies and the journal."""

    NO_OBJECT = "NO_OBJECT"
    AMBIGUOUS_OBJECT = "AMBIGUOUS_OBJECT"
    NOT_GRASPABLE = "NOT_GRASPABLE"
    UNKNOWN_PERSON = "UNKNOWN_PERSON"
    UNKNOWN_BIN = "UNKNOWN_BIN"
    BAD_TAG = "BAD_TAG"
    EMPTY_TRANSCRIPT = "EMPTY_TRANSCRIPT"
    LOW_CONFIDENCE = "LOW_CONFIDENCE"
    #: two different places named in one command ("to alice ... in tag two"); not in the issue's
    #: list, which has no code for it, and silently picking one would deliver to the wrong place
    AMBIGUOUS_DESTINATION = "AMBIGUOUS_DESTINATION"
    #: a command dict of the wrong shape (a socket client or an online parser), not a transcript
    BAD_COMMAND = "BAD_COMMAND"


class ParseError(FetchdError, ValueError):
    """A transcript or command that cannot be carried out: ``code`` says why, the message what is allowed."""

    def __init__(self, code: ErrorCode | str, message: str, transcript: str = "") -> None:
        super().__init__(message)
        self.code = ErrorCode(code)
        self.transcript = transcript

    def to_dict(self) -> dict[str, str]:
        return {"code": self.code.value, "message": str(self), "transcript": self.transcript}


class DestinationKind(str, enum.Enum):
    HOME = "home"
    PERSON = "person"
    TAG = "tag"


@dataclass(frozen=True)
class Destination:
    """Where the object goes: ``home`` (where the command was given), a ``person`` by name, a ``tag`` by id.

    A tag destination may also carry the bin's ``name`` (for replies); its id is what counts.
    """

    kind: DestinationKind
    name: str | None = None
    id: int | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", DestinationKind(self.kind))
        except ValueError:
            raise ParseError(ErrorCode.BAD_COMMAND, f"destination kind {safe_repr(self.kind)} is not one of: "
                             f"{', '.join(k.value for k in DestinationKind)}") from None
        if self.kind is DestinationKind.HOME:
            if self.name is not None or self.id is not None:
                raise ParseError(ErrorCode.BAD_COMMAND, "a home destination has neither a name nor an id")
        elif self.kind is DestinationKind.PERSON:
            if not isinstance(self.name, str) or not self.name.strip() or self.id is not None:
                raise ParseError(ErrorCode.BAD_COMMAND,
                                 f"a person destination needs a name and no id, got name {safe_repr(self.name)}")
            object.__setattr__(self, "name", " ".join(self.name.split()))
        else:
            if not isinstance(self.id, int) or isinstance(self.id, bool) or self.id < 0:
                raise ParseError(ErrorCode.BAD_TAG,
                                 f"a tag destination needs a whole-number id >= 0, got {safe_repr(self.id)}")
            if self.name is not None and (not isinstance(self.name, str) or not self.name.strip()):
                raise ParseError(ErrorCode.BAD_COMMAND, f"a tag's bin name must be non-empty text, got "
                                 f"{safe_repr(self.name)}")

    @classmethod
    def home(cls) -> "Destination":
        return cls(DestinationKind.HOME)

    @classmethod
    def person(cls, name: str) -> "Destination":
        return cls(DestinationKind.PERSON, name=name)

    @classmethod
    def tag(cls, tag_id: int, name: str | None = None) -> "Destination":
        return cls(DestinationKind.TAG, name=name, id=tag_id)

    def target(self) -> Target | None:
        """What to search for on delivery (a person or a tag), None for home (a pose, not a target)."""
        if self.kind is DestinationKind.PERSON:
            return Target.person(self.name)
        if self.kind is DestinationKind.TAG:
            return Target.tag(self.id)
        return None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind.value}
        if self.id is not None:
            out["id"] = self.id
        if self.name is not None:
            out["name"] = self.name
        return out

    @classmethod
    def from_dict(cls, data: Any) -> "Destination":
        if not isinstance(data, Mapping):
            raise ParseError(ErrorCode.BAD_COMMAND, "destination must be an object like "
                             '{"kind": "person", "name": "alice"}, got ' + safe_repr(data))
        extra = set(data) - {"kind", "name", "id"}
        if extra or "kind" not in data:
            raise ParseError(ErrorCode.BAD_COMMAND, "destination takes the keys kind (home, person or tag), "
                             f"name and id; got {sorted(map(str, data))}")
        return cls(data["kind"], name=data.get("name"), id=data.get("id"))

    @classmethod
    def from_text(cls, text: str) -> "Destination":
        """A destination as ``fetchctl fetch X --to Y`` types it: home/me, ``tag:N``, ``person:NAME`` or a name.

        A bare name is left as a person; :meth:`Command.validate` turns a bin's
        name into its tag (it alone knows the bins).
        """
        raw = " ".join(str(text).split())
        if normalise(raw) in ("", "home", "me", "here", "back"):
            return cls.home()
        try:
            target = Target.parse(raw)
        except TargetError as exc:
            raise ParseError(ErrorCode.BAD_TAG if "tag" in raw.lower() else ErrorCode.BAD_COMMAND,
                             str(exc)) from None
        if target.kind.value == "tag":
            return cls.tag(target.tag_id)
        return cls.person(target.name)

    def describe(self) -> str:
        """How a reply says it: "to Alice", "to the banana bin", "to tag 3", "back here"."""
        if self.kind is DestinationKind.HOME:
            return "back here"
        if self.kind is DestinationKind.PERSON:
            return f"to {self.name}"
        return f"to the {self.name}" if self.name else f"to tag {self.id}"


@dataclass(frozen=True)
class Command:
    """One fetch: ``action`` (``fetch``), the ``object`` class, and its :class:`Destination`."""

    action: str
    object: str
    destination: Destination

    def __post_init__(self) -> None:
        if self.action not in ACTIONS:
            raise ParseError(ErrorCode.BAD_COMMAND, f"action {safe_repr(self.action)} is not one of: "
                             f"{', '.join(ACTIONS)}")
        if not isinstance(self.object, str) or not normalise(self.object):
            raise ParseError(ErrorCode.NO_OBJECT, f"a command needs an object class, got {safe_repr(self.object)}")
        object.__setattr__(self, "object", normalise(self.object))
        if not isinstance(self.destination, Destination):
            raise ParseError(ErrorCode.BAD_COMMAND, "destination must be a Destination")

    @classmethod
    def fetch(cls, obj: str, destination: Destination | None = None) -> "Command":
        return cls("fetch", obj, destination or Destination.home())

    def to_dict(self) -> dict[str, Any]:
        return {"action": self.action, "object": self.object, "destination": self.destination.to_dict()}

    @classmethod
    def from_dict(cls, data: Any) -> "Command":
        """The command in ``data`` (its JSON shape), or :class:`ParseError` saying what is wrong."""
        if not isinstance(data, Mapping):
            raise ParseError(ErrorCode.BAD_COMMAND, 'a command is an object like {"action": "fetch", '
                             '"object": "banana", "destination": {"kind": "home"}}, got ' + safe_repr(data))
        keys = set(data)
        if keys - {"action", "object", "destination"} or not {"object", "destination"} <= keys:
            raise ParseError(ErrorCode.BAD_COMMAND, "a command takes the keys action, object and destination; "
                             f"got {sorted(map(str, data))}")
        return cls(data.get("action", "fetch"), data["object"], Destination.from_dict(data["destination"]))

    def object_target(self) -> Target:
        return Target.object_class(self.object)

    def describe(self) -> str:
        """The command in words: "bring the banana to Alice"."""
        verb = "put" if self.destination.kind is DestinationKind.TAG else "bring"
        dest = self.destination.describe()
        if verb == "put":
            dest = "in" + dest[2:]
        return f"{verb} the {self.object} {dest}"

    # -- validation against what the robot knows ------------------------------------------------
    def validate(self, vocab: Vocabulary) -> "Command":
        """This command in the vocabulary's own spelling, or :class:`ParseError` with the code and what is allowed.

        The object must be a graspable class; a person must be enrolled; a tag id
        must exist in the family, and a bin name must be a configured destination
        (a person-kind name that is a bin's name becomes that bin's tag).
        """
        cls_name = vocab.object_class(self.object)
        if cls_name is None:
            raise ParseError(ErrorCode.NO_OBJECT, f"{safe_repr(self.object)} is no object I know; "
                             f"I can fetch: {vocab.describe_objects()}")
        if not vocab.is_graspable(cls_name):
            raise ParseError(ErrorCode.NOT_GRASPABLE, f"I cannot pick up a {cls_name}; "
                             f"I can fetch: {vocab.describe_objects()}")
        dest = self.destination
        if dest.kind is DestinationKind.PERSON:
            who = vocab.person(dest.name)
            if who is not None:
                dest = Destination.person(who)
            elif (b := vocab.bin_named(dest.name)) is not None:
                dest = Destination.tag(b.id, b.name)
            else:
                # a bare name may have been meant as a bin ("fetch X --to 'kitchen bin'"): say both
                bins = f"; nor is there a bin called that (bins: {vocab.describe_bins()})" if vocab.bins else ""
                raise ParseError(ErrorCode.UNKNOWN_PERSON, f"I do not know anyone called {safe_repr(dest.name)}; "
                                 f"I know: {vocab.describe_people()}{bins}")
        elif dest.kind is DestinationKind.TAG:
            if not vocab.tag_id_valid(dest.id):
                raise ParseError(ErrorCode.BAD_TAG, f"there is no tag {dest.id}: tag ids run from 0 to "
                                 f"{vocab.tag_limit - 1}")
            named = vocab.bin_with_id(dest.id)
            if dest.name is not None:
                by_name = vocab.bin_named(dest.name)
                if by_name is None:
                    raise ParseError(ErrorCode.UNKNOWN_BIN, f"there is no bin called {safe_repr(dest.name)}; "
                                     f"bins: {vocab.describe_bins()}")
                if by_name.id != dest.id:
                    raise ParseError(ErrorCode.UNKNOWN_BIN, f"the {by_name.name} carries tag {by_name.id}, "
                                     f"not tag {dest.id}")
            dest = Destination.tag(dest.id, named.name if named else None)
        return Command(self.action, cls_name, dest)
