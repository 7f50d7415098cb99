"""The Gemini parser against a local stub of generateContent: the request it sends, and every answer validated."""

from __future__ import annotations

import json

import pytest

from fetchd import config
from fetchd.mission.command import Command, Destination, ErrorCode, ParseError
from fetchd.mission.gemini import GeminiParser, response_schema
from fetchd.mission.vocabulary import GRASPABLE_COCO, TagBin, Vocabulary
from fetchd.speech.errors import BackendUnavailable, RecognitionFailed
from tests.speech.stub_http import stub_server   # a local stub of the API (http.server, a thread)



VOCAB = Vocabulary(objects=GRASPABLE_COCO, people=("Alice", "Bob"), bins=(TagBin(2, "banana bin"),))


def answer(obj):
    text = obj if isinstance(obj, str) else json.dumps(obj)
    body = {"candidates": [{"content": {"role": "model", "parts": [{"text": text}]}, "finishReason": "STOP"}],
            "modelVersion": "stub"}
    return lambda req: (200, "application/json", json.dumps(body).encode())


class Stub:
    """One stub server and one client for the module (a google-genai client takes ~1 s to make)."""

    def __init__(self):
        self.reply = answer({})
        self._cm = stub_server(lambda req: self.reply(req))
        self.url, self.seen = self._cm.__enter__()
        self.parser = GeminiParser(VOCAB, "test-key", model="gemini-stub", base_url=self.url, timeout=5)

    def __call__(self, reply):
        self.reply = reply
        self.seen.clear()
        return self.parser


@pytest.fixture(scope="module")
def stub():
    s = Stub()
    yield s
    s._cm.__exit__(None, None, None)


def test_sends_the_schema_and_reads_the_command(stub):
    reply = {"action": "fetch", "object": "mug", "destination": {"kind": "person", "name": "alice", "id": None}}
    c = stub(answer(reply)).parse("take my mug over to alice")
    seen = stub.seen
    assert c == Command.fetch("cup", Destination.person("Alice"))          # validated: the robot's spelling
    req = seen[0]
    assert req["method"] == "POST" and req["path"].endswith("/models/gemini-stub:generateContent")
    assert req["headers"].get("x-goog-api-key") == "test-key"
    body = json.loads(req["body"])
    assert body["contents"][0]["parts"][0]["text"] == "take my mug over to alice"
    gen = body["generationConfig"]
    assert gen["responseMimeType"] == "application/json"
    assert gen["responseJsonSchema"]["properties"]["destination"]["properties"]["kind"]["enum"] == \
        ["home", "person", "tag"]
    assert "banana bin" in json.dumps(body["systemInstruction"])


def test_a_bin_by_name_gets_its_tag_id(stub):
    p = stub(answer({"action": "fetch", "object": "apple", "destination": {"kind": "tag", "name": "banana bin"}}))
    assert p.parse("apple in the banana bin").destination == Destination.tag(2, "banana bin")


@pytest.mark.parametrize("reply, code", [
    ({"action": "fetch", "object": "chair", "destination": {"kind": "home"}}, ErrorCode.NOT_GRASPABLE),
    ({"action": "fetch", "object": "banana", "destination": {"kind": "person", "name": "zed"}},
     ErrorCode.UNKNOWN_PERSON),
    ({"action": "fetch", "object": "banana", "destination": {"kind": "tag", "id": 9999}}, ErrorCode.BAD_TAG),
    ({"action": "fetch", "object": "banana", "destination": {"kind": "tag", "name": "red bin"}},
     ErrorCode.UNKNOWN_BIN),
    ({"error": "AMBIGUOUS_OBJECT", "error_detail": "banana or apple?"}, ErrorCode.AMBIGUOUS_OBJECT),
    ({"error": "MADE_UP"}, ErrorCode.BAD_COMMAND),
    ({"action": "fly", "object": "banana", "destination": {"kind": "home"}}, ErrorCode.BAD_COMMAND),
    ("this is not json", ErrorCode.BAD_COMMAND),
])
def test_bad_answers_are_refused_with_the_parsers_codes(stub, reply, code):
    with pytest.raises(ParseError) as err:
        stub(answer(reply)).parse("bring something")
    assert err.value.code is code
    assert err.value.transcript == "bring something"


def test_transcript_checks_happen_before_any_request(stub):
    p = stub(answer({}))
    with pytest.raises(ParseError) as err:
        p.parse("  ")
    assert err.value.code is ErrorCode.EMPTY_TRANSCRIPT
    with pytest.raises(ParseError) as err:
        p.parse("bring me the banana", confidence=0.2)     # below the default 0.5
    assert err.value.code is ErrorCode.LOW_CONFIDENCE
    assert stub.seen == []


def test_service_errors_and_missing_key(stub):
    denied = b'{"error": {"code": 403, "message": "API key not valid", "status": "PERMISSION_DENIED"}}'
    with pytest.raises(RecognitionFailed, match="API key not valid"):
        stub(lambda req: (403, "application/json", denied)).parse("bring me the banana")
    with pytest.raises(BackendUnavailable, match="GEMINI_API_KEY"):
        GeminiParser(VOCAB, "")


def test_from_config_reads_key_from_the_environment(monkeypatch):
    monkeypatch.setenv("MY_GEMINI", "env-key")
    with stub_server(answer({"action": "fetch", "object": "banana", "destination": {"kind": "home"}})) as (url, seen):
        cfg = config.merge(config.defaults(), {"speech": {"parser": "gemini", "gemini_base_url": url,
                                                          "gemini_key_env": "MY_GEMINI"}})
        assert GeminiParser.from_config(cfg, VOCAB).parse("banana please") == Command.fetch("banana")
    assert seen[0]["headers"].get("x-goog-api-key") == "env-key"


def test_schema_lists_what_the_robot_knows():
    s = response_schema(VOCAB)
    assert "banana" in s["properties"]["object"]["enum"]
    assert "person" not in s["properties"]["object"]["enum"]
    assert s["properties"]["destination"]["properties"]["name"]["enum"] == ["Alice", "Bob", "banana bin"]
    assert s["properties"]["destination"]["properties"]["id"]["maximum"] == 586
