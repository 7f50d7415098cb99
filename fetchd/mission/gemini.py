"""The online parser: Gemini turns a transcript into the command JSON (the reference design's choice).

Why it exists beside the rules: a language model copes with phrasings no rule
foresaw ("my banana, the yellow one, bring it over to Alice's spot"). Why it
is never trusted: its answer is constrained by a JSON response schema — the
same ``{action, object, destination: {kind, name, id}}`` shape, with the
object and names as enums of what the robot knows — and then read back
through :meth:`Command.from_dict` and validated against the
:class:`~.vocabulary.Vocabulary` like any other command, so a hallucinated
object or person is refused with the same codes as the rule parser's.

The model may also answer with an ``error`` (one of the parser's codes) when
the transcript names no object, several, or someone unknown. The endpoint is
configurable (``speech.gemini_base_url``) so tests run against a local stub of
``generateContent``; nothing in a test reaches the network.
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping

from ..speech.errors import BackendUnavailable, RecognitionFailed
from ..textsafe import safe_repr
from .command import Command, ErrorCode, ParseError
from .parser import DEFAULT_MIN_CONFIDENCE, check_transcript
from .vocabulary import Vocabulary

#: the codes the model may answer with instead of a command
MODEL_ERRORS = (ErrorCode.NO_OBJECT, ErrorCode.AMBIGUOUS_OBJECT, ErrorCode.NOT_GRASPABLE,
                ErrorCode.UNKNOWN_PERSON, ErrorCode.UNKNOWN_BIN, ErrorCode.BAD_TAG,
                ErrorCode.AMBIGUOUS_DESTINATION)


def response_schema(vocab: Vocabulary) -> dict[str, Any]:
    """The JSON schema Gemini must answer in, with the robot's objects, people and bins as enums."""
    dest: dict[str, Any] = {
        "type": "object",
        "properties": {
            "kind": {"type": "string", "enum": ["home", "person", "tag"]},
            "name": {"type": "string", "description": "the person's name, or the bin's name for a tag"},
            "id": {"type": "integer", "minimum": 0, "maximum": vocab.tag_limit - 1,
                   "description": "the tag id, for kind tag"},
        },
        "required": ["kind"],
    }
    names = list(vocab.people) + [b.name for b in vocab.bins]
    if names:
        dest["properties"]["name"]["enum"] = names
    return {
        "type": "object",
        "properties": {
            "action": {"type": "string", "enum": ["fetch"]},
            "object": {"type": "string", "enum": list(vocab.objects) + sorted(
                set(vocab.classes) - set(vocab.objects) - {"person"})},
            "destination": dest,
            "error": {"type": "string", "enum": [e.value for e in MODEL_ERRORS],
                      "description": "set instead of a command when the request cannot be one"},
            "error_detail": {"type": "string"},
        },
    }


def instructions(vocab: Vocabulary) -> str:
    bins = "; ".join(f"'{b.name}' is tag {b.id}" for b in vocab.bins) or "none"
    return (
        "You turn a spoken request to a home robot into one JSON command. The robot fetches one object "
        "and delivers it: home (back to the speaker: 'me', 'here', 'back'), to a person by name, or into "
        "a bin marked with an AprilTag (kind tag with its id; named bins: " + bins + "). "
        f"Objects it can fetch: {', '.join(vocab.objects)}. Synonyms: "
        + ", ".join(f"{k} means {v}" for k, v in sorted(vocab.synonyms.items())) + ". "
        f"People it knows: {', '.join(vocab.people) or 'none'}. "
        "Speech recognition may write 'to', 'too' or 'two' for the same word. "
        "The action is always 'fetch'. If the request names no object, several objects, an object not in "
        "the list, an unknown person or an unknown bin, answer only with the matching 'error' code and an "
        "'error_detail'.")


class GeminiParser:
    """Gemini through ``google-genai``, with a JSON response schema; every answer validated."""

    name = "gemini"

    def __init__(self, vocab: Vocabulary, api_key: str, model: str = "gemini-2.5-flash",
                 base_url: str | None = None, timeout: float = 10.0,
                 min_confidence: float = DEFAULT_MIN_CONFIDENCE) -> None:
        if not api_key:
            raise BackendUnavailable("the gemini parser needs an API key: set speech.gemini_key or the "
                                     "environment variable speech.gemini_key_env names (GEMINI_API_KEY)")
        try:
            from google import genai
            from google.genai import types
        except ImportError:
            raise BackendUnavailable("the gemini parser needs the google-genai package "
                                     "(pip install 'fetchd[online]')") from None
        self._types = types
        self._errors = genai.errors
        opts = types.HttpOptions(base_url=base_url or None, timeout=int(timeout * 1000))
        self._client = genai.Client(api_key=api_key, http_options=opts)
        self.vocab = vocab
        self.model = model
        self.min_confidence = min_confidence
        self._config = types.GenerateContentConfig(
            system_instruction=instructions(vocab), temperature=0.0,
            response_mime_type="application/json", response_json_schema=response_schema(vocab))

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], vocab: Vocabulary) -> "GeminiParser":
        from .. import settings
        s = settings.section(cfg, "speech")
        key = s.gemini_key or (os.environ.get(s.gemini_key_env, "") if s.gemini_key_env else "")
        return cls(vocab, key, s.gemini_model, s.gemini_base_url or None, s.online_timeout, s.min_confidence)

    def parse(self, text: str, confidence: float | None = None) -> Command:
        clean = check_transcript(text, confidence, self.min_confidence)
        try:
            reply = self._client.models.generate_content(model=self.model, contents=clean, config=self._config)
            answer = reply.text
        except self._errors.APIError as exc:
            raise RecognitionFailed(f"Gemini ({self.model}) refused the request: {exc}") from None
        except Exception as exc:   # connection refused, timeout: the transport's own types
            raise RecognitionFailed(f"Gemini ({self.model}) did not answer: {exc}") from None
        try:
            data = json.loads(answer or "")
        except ValueError:
            raise ParseError(ErrorCode.BAD_COMMAND, f"Gemini answered {safe_repr(answer)}, not JSON", clean) from None
        return self.command_from(data, clean)

    def command_from(self, data: Any, transcript: str) -> Command:
        """The validated command in the model's answer, or the error it (or validation) gives."""
        if isinstance(data, Mapping) and data.get("error"):
            code = data["error"]
            if code not in {e.value for e in MODEL_ERRORS}:
                raise ParseError(ErrorCode.BAD_COMMAND, f"Gemini answered an unknown error {safe_repr(code)}",
                                 transcript)
            detail = data.get("error_detail") or "the request is not a command I can carry out"
            raise ParseError(code, f"{detail}; I can fetch: {self.vocab.describe_objects()}", transcript)
        if isinstance(data, Mapping):
            data = {k: v for k, v in data.items() if k not in ("error", "error_detail")}
            if isinstance(data.get("destination"), Mapping):
                # a schema's optional fields come back as null: drop them
                dest = {k: v for k, v in data["destination"].items() if v is not None}
                # a bin by name only: its id is ours to know
                if dest.get("kind") == "tag" and "id" not in dest and isinstance(dest.get("name"), str):
                    b = self.vocab.bin_named(dest["name"])
                    if b is None:
                        raise ParseError(ErrorCode.UNKNOWN_BIN, f"there is no bin called "
                                         f"{safe_repr(dest['name'])}; bins: {self.vocab.describe_bins()}",
                                         transcript)
                    dest["id"] = b.id
                data["destination"] = dest
        try:
            return Command.from_dict(data).validate(self.vocab)
        except ParseError as exc:
            exc.transcript = transcript
            raise
