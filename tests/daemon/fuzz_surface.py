"""Strategies and an oracle for fuzzing the whole JSON-RPC surface of a live daemon.

Shared by ``tests/daemon/test_rpc_surface_fuzz.py`` (CI) and ``bench/rpc_fuzz.py``
(long runs); the daemon rig and the runner that applies the invariants live in
``fuzz_rig.py``. Nothing here talks to a socket.

Generation is spec-driven: for every method the daemon lists, params are drawn
valid or invalid *per declared type* (numbers incl. huge integers and overflowing
literals, strings with lone surrogates, control characters or far too long,
nested objects, arrays, nulls, missing and unknown params, positional arrays),
and each structured request carries the error code it must get (or "ok": no
protocol error). Around those: arbitrary JSON as whole messages, batches, and
arbitrary byte lines. The oracle (:func:`expect_line`) is an independent
reading of JSON-RPC 2.0 that says, from the bytes alone, how many replies a
line must get and which ids they must carry.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any

from hypothesis import strategies as st

from fetchd.daemon import rpc

#: every code the daemon may answer with (rpc.py's table)
STANDARD_CODES = frozenset({rpc.PARSE_ERROR, rpc.INVALID_REQUEST, rpc.METHOD_NOT_FOUND,
                            rpc.INVALID_PARAMS, rpc.INTERNAL_ERROR, rpc.COMMAND_REJECTED,
                            rpc.PERMISSION_DENIED, rpc.TOO_MANY_CLIENTS, rpc.DAEMON_ERROR})
#: codes that mean "the request itself was wrong": never the answer to a valid request
PROTOCOL_CODES = frozenset({rpc.PARSE_ERROR, rpc.INVALID_REQUEST, rpc.METHOD_NOT_FOUND,
                            rpc.INVALID_PARAMS})
#: methods whose success may legitimately move something (a mission job started by ``fetch``,
#: ``command`` or ``listen``, or resumed, drives and grasps on its own)
MOTION_METHODS = frozenset({"drive", "head", "arm", "gripper", "goto", "explore", "approach",
                            "home", "pick", "grasp", "place", "release", "arm_pose",
                            "fetch", "command", "listen", "resume"})

AUTO, NOTIFY, ABSENT = "<auto id>", "<no id>", "<absent>"
AUTO_INT = 7_346_000_000_000


# ---------------------------------------------------------------- what the daemon offers

@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: str
    required: bool = True
    nullable: bool = False
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    choices: tuple[str, ...] | None = None


@dataclass(frozen=True, eq=False)
class Surface:
    """Method name -> its params (None: unchecked by-name params)."""

    methods: dict[str, tuple[ParamSpec, ...] | None]
    object_keys: tuple[str, ...] = ()     # plausible keys for "object" params (arm joints)
    fail_safe: frozenset[str] = frozenset()   # never refused for params (estop): bad ones run too


def surface_from(listing: list[dict], params_of=None, object_keys=()) -> Surface:
    """Build a Surface from the ``methods`` reply; ``params_of(name)`` may supply the
    daemon's Param objects (bounds and choices are not in the listing)."""
    methods: dict[str, tuple[ParamSpec, ...] | None] = {}
    for m in listing:
        if m["params"] is None:
            methods[m["name"]] = None
            continue
        full = {p.name: p for p in (params_of(m["name"]) or ())} if params_of else {}
        specs = []
        for p in m["params"]:
            f = full.get(p["name"])
            specs.append(ParamSpec(p["name"], p["type"], p["required"],
                                   getattr(f, "nullable", False), getattr(f, "min", None),
                                   getattr(f, "max", None), getattr(f, "min_exclusive", False),
                                   getattr(f, "choices", None)))
        methods[m["name"]] = tuple(specs)
    return Surface(methods, tuple(object_keys),
                   frozenset(m["name"] for m in listing if m.get("fail_safe")))


# ---------------------------------------------------------------- values

SPECIAL_CHARS = ["\ud800", "\udbff", "\udc00", "\udfff", "\x00", "\x01", "\x1b", "\x7f", "\x85",
                 "\x9f", "\u2028", "\u2029", "\ufeff", "\ufffd", "\n", "\r", "\t", '"', "\\",
                 "é", "\U0001f600", "\U0010ffff", "%s", "{}", "=", "READY=1"]
HUGE_INTS = [10 ** 399, -(10 ** 399), 10 ** 309, int(sys.float_info.max) + 1,
             2 ** 1024, 10 ** 4000]
EDGE_NUMBERS = [0, -0.0, 1, -1, 0.5, 1e-300, 5e-324, 1e308, -1e308, sys.float_info.max,
                2 ** 53, 2 ** 53 + 1, 2 ** 63, -(2 ** 63), 10 ** 20, int(sys.float_info.max)]
#: literals json.dumps cannot write: overflow to inf (-32602) or NaN/Infinity (-32700)
OVERFLOW_LITERALS = ["1e400", "-1e400", "1E+999", "-0.0e999999"]


@dataclass(frozen=True)
class RawNumber:
    """A number literal spliced into the rendered JSON as-is (e.g. ``1e400``)."""

    text: str


def _text_pool() -> tuple[str, ...]:
    """Interesting strings, built once: one draw picks one (drawing them char by char costs
    ~10 draws each, and hypothesis' cost is per draw)."""
    words = ["", "x", "linear", "state", "tag:1", "person:ann", "cup", "mapped", "é", "Ω≈ç"]
    pool = set(words) | set(SPECIAL_CHARS)
    for i, c in enumerate(SPECIAL_CHARS):
        pool.add(words[i % len(words)] + c)
        pool.add(c + words[(i + 3) % len(words)] + SPECIAL_CHARS[(i * 7) % len(SPECIAL_CHARS)])
        pool.add(c * 3)
    for n in (63, 64, 65, 199, 200, 201, 1000, 5000):
        pool.update({"x" * n, "é" * n, "\ud800" * n, ("ab\x00" * n)[:n]})
    return tuple(sorted(pool))


TEXT_POOL = _text_pool()
short_text = (st.sampled_from(tuple(t for t in TEXT_POOL if len(t) < 20))
              | st.text(max_size=6))
long_text = st.sampled_from(tuple(t for t in TEXT_POOL if len(t) >= 20))
texts = st.sampled_from(TEXT_POOL) | st.sampled_from(TEXT_POOL) | st.text(max_size=6)
finite = st.floats(allow_nan=False, allow_infinity=False)
numbers = (finite | st.integers(-10 ** 6, 10 ** 6) | st.sampled_from(EDGE_NUMBERS)
           | st.floats(-1.0, 1.0))
huge_ints = st.sampled_from(HUGE_INTS) | st.integers(309, 2000).map(lambda d: 7 * 10 ** d)
scalars = st.none() | st.booleans() | numbers | huge_ints | texts

def _json_pool() -> tuple[Any, ...]:
    """Nested values built once (nesting, odd keys, surrogates in keys, huge numbers)."""
    leaves = [None, True, False, 0, -0.0, 1.5, 10 ** 400, -(10 ** 20), 5e-324, "", "\ud800",
              "\x00\x1b", "x" * 300, [], {}]
    pool: list[Any] = list(leaves)
    for i, leaf in enumerate(leaves):
        key = TEXT_POOL[(i * 37) % len(TEXT_POOL)][:40]
        pool += [[leaf], [leaf, [leaf]], {key: leaf}, {key: {key: [leaf]}}, {"\udfff": leaf, "": [leaf]}]
    pool.append(json.loads("[" * 200 + "]" * 200))
    pool.append({"a": {"b": {"c": {"d": {"e": [1, [2, [3, [4]]]]}}}}})
    return tuple(pool)


JSON_POOL = _json_pool()
json_values = (scalars | st.sampled_from(JSON_POOL) | st.sampled_from(JSON_POOL)
               | st.recursive(scalars, lambda c: st.lists(c, max_size=3)
                              | st.dictionaries(short_text, c, max_size=3), max_leaves=4))
valid_ids = (st.integers(-(2 ** 63), 2 ** 63) | huge_ints | st.sampled_from([0, -1, 1.5, -0.0, 1e300])
             | short_text | long_text | st.none())
invalid_ids = st.booleans() | st.lists(scalars, max_size=2) | st.dictionaries(short_text, scalars,
                                                                               max_size=2)


def fits_double(value: Any) -> bool:
    """No integer inside ``value`` is beyond what a double holds."""
    if isinstance(value, int) and not isinstance(value, bool):
        return abs(value) <= sys.float_info.max
    if isinstance(value, dict):
        return all(fits_double(v) for v in value.values())
    if isinstance(value, list):
        return all(fits_double(v) for v in value)
    return True


def valid_id(value: Any) -> bool:
    """JSON-RPC id rule as rpc.validate applies it: string, integer, finite number or null."""
    if value is None or isinstance(value, str):
        return True
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    return isinstance(value, float) and math.isfinite(value)


# ---------------------------------------------------------------- params per declared type

def _in_range(p: ParamSpec, v: Any) -> bool:
    return ((p.min is None or v > p.min or (v == p.min and not p.min_exclusive))
            and (p.max is None or v <= p.max))


def _number_range(p: ParamSpec) -> st.SearchStrategy:
    """Valid numbers: mostly small (so motion commands are sometimes within the limits),
    then anything finite, integers up to 10**300, and the edge values that fit."""
    lo = p.min if p.min is not None else -sys.float_info.max
    hi = p.max if p.max is not None else sys.float_info.max
    floats = st.floats(lo, hi, exclude_min=p.min_exclusive and p.min is not None,
                       allow_nan=False, allow_infinity=False)
    big = 10 ** 300
    ints = st.integers(max(math.ceil(lo), -big), min(math.floor(hi), big)).filter(
        lambda v: _in_range(p, v))
    near = st.floats(max(lo, -0.7), min(hi, 0.7), exclude_min=p.min_exclusive and lo >= -0.7,
                     allow_nan=False) if max(lo, -0.7) < min(hi, 0.7) else floats
    edges = [v for v in EDGE_NUMBERS if _in_range(p, v)]
    return near | near | floats | ints | (st.sampled_from(edges) if edges else floats)


def valid_value(p: ParamSpec, surface: Surface) -> st.SearchStrategy:
    return _valid_value(p, surface.object_keys)


@functools.lru_cache(maxsize=None)    # building strategies costs more than drawing from them
def _valid_value(p: ParamSpec, object_keys: tuple[str, ...]) -> st.SearchStrategy:
    if p.type in ("number", "integer"):
        s = _number_range(p)
        if p.type == "integer":
            s = st.integers(int(max(p.min if p.min is not None else -2 ** 53, -2 ** 53)),
                            int(min(p.max if p.max is not None else 2 ** 53, 2 ** 53)))
            if p.min_exclusive and p.min is not None:
                s = s.filter(lambda v: v > p.min)
    elif p.type == "string":
        s = st.sampled_from(p.choices) if p.choices else texts
        if p.max is not None and not p.choices:
            s = s.map(lambda t: t[:int(p.max)])
    elif p.type == "string[]":
        s = st.lists(st.sampled_from(p.choices) if p.choices else texts, max_size=4)
    elif p.type == "boolean":
        s = st.booleans()
    else:
        keys = st.sampled_from(object_keys) | short_text if object_keys else short_text
        s = st.dictionaries(keys, numbers | json_values.filter(fits_double), max_size=4)
    return (s | st.none()) if p.nullable else s


@functools.lru_cache(maxsize=None)
def invalid_value(p: ParamSpec) -> st.SearchStrategy:
    """Values Param.check must refuse (-32602) for this spec."""
    non_null = st.just(None) if not p.nullable else st.nothing()
    if p.type in ("number", "integer"):
        opts = [texts, st.booleans(), st.lists(numbers, max_size=2), st.dictionaries(short_text, numbers,
                max_size=2), huge_ints, huge_ints.map(lambda v: -v),
                st.sampled_from(OVERFLOW_LITERALS[:3]).map(RawNumber), non_null]
        if p.type == "integer":
            opts += [st.sampled_from([0.5, 1e300, -2.5]), st.just(2 ** 53 + 1), st.just(-(2 ** 60))]
        if p.min is not None:
            opts.append(st.just(p.min) if p.min_exclusive else st.just(p.min - 1))
            opts.append(st.floats(max_value=p.min, exclude_max=not p.min_exclusive, allow_nan=False,
                                  allow_infinity=False).filter(lambda v: v < p.min or p.min_exclusive))
        if p.max is not None:
            opts.append(st.floats(min_value=p.max, exclude_min=True, allow_nan=False,
                                  allow_infinity=False))
        return st.one_of(opts)
    if p.type == "string":
        opts = [numbers, st.booleans(), st.lists(texts, max_size=2), st.dictionaries(short_text, texts,
                max_size=2), non_null]
        if p.choices:
            opts.append(texts.filter(lambda t: t not in p.choices))
            opts.append(st.sampled_from(p.choices).map(lambda c: c.upper() + "\ud800"))
        if p.max is not None:
            opts.append(st.integers(int(p.max) + 1, int(p.max) + 3000).map(lambda n: "é" * n))
        return st.one_of(opts)
    if p.type == "string[]":
        opts = [texts, numbers, st.booleans(), st.lists(numbers | st.none(), min_size=1, max_size=3),
                st.dictionaries(short_text, texts, max_size=2), non_null]
        if p.choices:
            opts.append(st.lists(texts.filter(lambda t: t not in p.choices), min_size=1, max_size=3))
        return st.one_of(opts)
    if p.type == "boolean":
        return st.one_of(numbers, texts, st.sampled_from([0, 1, "true"]), non_null)
    return st.one_of(numbers, texts, st.booleans(), st.lists(json_values, max_size=3), non_null,
                     st.dictionaries(short_text, huge_ints, min_size=1, max_size=2),
                     huge_ints.map(lambda v: {"a": [{"b": v}]}))


MUTATIONS = ("none", "none", "none", "missing", "unknown", "type", "type", "too_many")
_unchecked_obj = st.dictionaries(short_text, json_values, max_size=3)
_arrays = st.lists(json_values, max_size=3)


def _pick(draw, seq):
    """``draw(st.sampled_from(seq))`` without building a strategy per call (it is costly)."""
    return seq[draw(st.integers(0, len(seq) - 1))]


@st.composite
def params_for(draw, specs: tuple[ParamSpec, ...] | None, surface: Surface) -> tuple[Any, Any]:
    """(params, expectation): "ok" when valid per the spec, else -32602."""
    if specs is None:       # unchecked: any object passes, an array is refused
        if draw(st.booleans()):
            return draw(_unchecked_obj), "ok"
        return draw(_arrays), rpc.INVALID_PARAMS
    values = {}
    for p in specs:
        if p.required or draw(st.booleans()):
            values[p.name] = draw(valid_value(p, surface))
    mutation = _pick(draw, MUTATIONS)
    expect: Any = "ok"
    required = [p for p in specs if p.required]
    if mutation == "missing" and required:
        del values[_pick(draw, required).name]
        expect = rpc.INVALID_PARAMS
    elif mutation == "unknown":
        name = draw(texts)
        while name in values or any(name == p.name for p in specs):
            name += "_"
        values[name] = draw(json_values)
        expect = rpc.INVALID_PARAMS
    elif mutation == "type" and specs:
        p = _pick(draw, specs)
        values[p.name] = draw(invalid_value(p))
        expect = rpc.INVALID_PARAMS
    elif mutation == "too_many":
        return [draw(json_values) for _ in range(len(specs) + 1)], rpc.INVALID_PARAMS
    if mutation != "unknown" and draw(st.integers(0, 3)) == 0:   # by position, no gaps
        last = max([i for i, p in enumerate(specs) if p.name in values], default=-1)
        if all(p.name in values for p in specs[:last + 1]):
            return [values[p.name] for p in specs[:last + 1]], expect
    if not values and draw(st.booleans()):
        return ABSENT, expect
    return values, expect


# ---------------------------------------------------------------- messages

@dataclass(frozen=True)
class Req:
    """A structured request; ``expect`` is the code it must get, "ok", or None (no claim)."""

    method: Any
    params: Any = ABSENT
    id: Any = AUTO
    jsonrpc: Any = "2.0"
    extra: tuple = ()
    expect: Any = "ok"


@dataclass(frozen=True)
class Raw:
    """A line sent as is (arbitrary bytes, a JSON value, a batch of raw values)."""

    data: bytes


ID_MODES = (AUTO,) * 6 + (NOTIFY, "weird", "bad")
ODD_METHODS = ("Drive", "rpc.ping", "drive ", "status\x00", "", "\ud800")
BAD_JSONRPC = (ABSENT, "1.0", 2.0, "2.0\ud800", None)
BAD_METHOD = (ABSENT, "", 7, None, ["drive"])
ENVELOPE = ("jsonrpc", "id", "method", "params")


@st.composite
def requests(draw, surface: Surface) -> Req:
    names = sorted(surface.methods)
    if draw(st.integers(0, 9)):
        method = _pick(draw, names)
        params, expect = draw(params_for(surface.methods[method], surface))
        if method in surface.fail_safe and expect == rpc.INVALID_PARAMS:
            expect = "ok"
    else:
        method = draw(texts) if draw(st.booleans()) else _pick(draw, ODD_METHODS)
        if method in surface.methods:
            method += "?"
        params = _pick(draw, (ABSENT, {}, []))
        expect = rpc.METHOD_NOT_FOUND if method else rpc.INVALID_REQUEST
    ident = _pick(draw, ID_MODES)
    if ident == "weird":
        ident = draw(valid_ids)
    elif ident == "bad":
        ident, expect = draw(invalid_ids), rpc.INVALID_REQUEST
    envelope = draw(st.integers(0, 31))
    jsonrpc, extra = "2.0", ()
    if envelope == 0:
        jsonrpc, expect = _pick(draw, BAD_JSONRPC), rpc.INVALID_REQUEST
    elif envelope == 1:
        key = draw(short_text)
        extra, expect = ((key + "!" if key in ENVELOPE else key, 1),), rpc.INVALID_REQUEST
    elif envelope == 2:
        params, expect = draw(scalars), rpc.INVALID_REQUEST
        if params is None:
            params = "null"
    elif envelope == 3:
        method, expect = _pick(draw, BAD_METHOD), rpc.INVALID_REQUEST
    return Req(method, params, ident, jsonrpc, extra, expect)


def mutate_bytes(data: bytes, cut: int, flip: int, byte: int) -> bytes:
    """Truncate or overwrite one byte of a rendered request."""
    if not data:
        return data
    if cut:
        return data[:cut % len(data)]
    i = flip % len(data)
    return data[:i] + bytes([byte]) + data[i + 1:]


def oversize_line(n: int) -> bytes:
    """A ``ping`` padded to ``n`` bytes (around the 64 KiB limit)."""
    head, tail = b'{"jsonrpc":"2.0","id":1,"method":"ping","params":{"pad":"', b'"}}'
    return head + b"x" * max(0, n - len(head) - len(tail)) + tail


_bytes = st.binary(max_size=48)
LITERALS = ("NaN", "Infinity", "-Infinity", "1e400", "1" + "0" * 4400, " ", "", "\t\r", "[]", "[[]]",
            "[1]", "{}", "null", '"\\ud800"')


@st.composite
def messages(draw, surface: Surface) -> Req | Raw:
    """One line: mostly structured requests, then batches, raw JSON and raw bytes."""
    kind = draw(st.integers(0, 39))
    if kind < 28:
        return draw(requests(surface))
    if kind < 32:
        items = [draw(requests(surface)) if draw(st.integers(0, 2)) else _RawJson(draw(json_values))
                 for _ in range(draw(st.integers(0, 4)))]
        return _Batch(tuple(items))
    if kind < 34:
        return Raw(_dumps(draw(json_values)).encode())
    if kind < 36:
        line = draw(_bytes).replace(b"\n", b"")
        return Raw(line)
    if kind < 38:
        req = draw(requests(surface))
        return _Mutated(req, draw(st.integers(0, 3)) and draw(st.integers(1, 200)),
                        draw(st.integers(0, 200)), draw(st.integers(0, 255)))
    if kind == 38:
        literal = _pick(draw, LITERALS)
        return Raw(('{"jsonrpc":"2.0","id":2,"method":"drive","params":{"linear":%s,"angular":0}}'
                    % literal if draw(st.booleans()) and literal.strip() else literal).encode())
    return Raw(oversize_line(rpc.MAX_MESSAGE_BYTES + draw(st.integers(-2, 2))))


@dataclass(frozen=True)
class _RawJson:
    value: Any


@dataclass(frozen=True)
class _Batch:
    items: tuple


@dataclass(frozen=True)
class _Mutated:
    req: Req
    cut: int
    flip: int
    byte: int


def cases(surface: Surface) -> st.SearchStrategy:
    """One case: 1-3 lines (a status sentinel follows each case)."""
    return st.lists(messages(surface), min_size=1, max_size=3)


# ---------------------------------------------------------------- rendering

class Renderer:
    """Turns messages into lines, giving AUTO ids unique values and remembering, per id,
    the code each structured request must get."""

    def __init__(self) -> None:
        self.counter = 0
        self.expect: dict[str, Any] = {}     # canonical id -> expectation

    def line(self, msg: Any) -> bytes:
        if isinstance(msg, Raw):
            return msg.data
        if isinstance(msg, _Mutated):   # the bytes change: no claim about the code
            data = self.line(dataclasses.replace(msg.req, expect=None))
            return mutate_bytes(data, msg.cut, msg.flip, msg.byte).replace(b"\n", b"")
        if isinstance(msg, _Batch):
            value: Any = [self._obj(m) if isinstance(m, Req) else m.value for m in msg.items]
        else:
            value = self._obj(msg)
        if self.counter % 3 == 0:        # now and then raw UTF-8 rather than \u escapes
            try:
                return _dumps(value, ascii=False).encode("utf-8")
            except UnicodeEncodeError:
                pass                      # a lone surrogate: only the escaped form is valid
        return _dumps(value).encode("utf-8")

    def _obj(self, req: Req) -> dict:
        obj: dict[str, Any] = {}
        if req.jsonrpc is not ABSENT:
            obj["jsonrpc"] = req.jsonrpc
        if req.id is AUTO:
            self.counter += 1
            # far from anything a strategy draws, so a fuzzed id never takes another's claim
            ident = AUTO_INT + self.counter if self.counter % 2 else f"auto\x02{self.counter}"
            obj["id"] = ident
            if req.expect is not None:
                self.expect[canon(ident)] = req.expect
        elif req.id is not NOTIFY:
            obj["id"] = req.id
        if req.method is not ABSENT:
            obj["method"] = req.method
        if req.params is not ABSENT:
            obj["params"] = None if req.params == "null" else req.params
        obj.update(req.extra)
        return obj


def _dumps(value: Any, ascii: bool = True) -> str:
    """JSON with ``\\uXXXX`` escapes (lone surrogates cannot be sent as UTF-8) and RawNumber
    placeholders spliced in."""
    raws: list[str] = []

    def default(o: Any) -> Any:
        if isinstance(o, RawNumber):
            raws.append(o.text)
            return f"\x01RAW{len(raws) - 1}\x01"
        raise TypeError(type(o).__name__)
    text = json.dumps(value, default=default, allow_nan=False, ensure_ascii=ascii)
    for i, raw in enumerate(raws):
        text = text.replace(json.dumps(f"\x01RAW{i}\x01"), raw)
    return text


# ---------------------------------------------------------------- the oracle

_SURR = re.compile("[\ud800-\udfff]")


def _scrub(value: Any) -> Any:
    if isinstance(value, str):
        return _SURR.sub("\ufffd", value)
    if isinstance(value, list):
        return [_scrub(v) for v in value]
    if isinstance(value, dict):
        return {_scrub(k): _scrub(v) for k, v in value.items()}
    return value


def canon(ident: Any) -> str:
    return json.dumps(_scrub(ident), sort_keys=True)


@dataclass
class Entry:
    echo: Any                    # the id the reply must carry (None when it cannot be recovered)
    notification: bool
    method: str | None           # for a structurally valid request
    code: int | None = None      # the error it must get, when the envelope decides


@dataclass
class LineExpect:
    replies: int                 # reply lines: 0 or 1
    batch: bool = False
    entries: list[Entry] = field(default_factory=list)

    @property
    def answered(self) -> list[Entry]:
        return [e for e in self.entries if not e.notification]


def _reject(name: str) -> Any:
    raise ValueError(name)


def entry(obj: Any) -> Entry:
    if not isinstance(obj, dict):
        return Entry(None, False, None, rpc.INVALID_REQUEST)
    has_id = "id" in obj
    echo = obj["id"] if has_id and valid_id(obj["id"]) else None
    ok = (obj.get("jsonrpc") == "2.0" and (not has_id or valid_id(obj["id"]))
          and isinstance(obj.get("method"), str) and bool(obj["method"])
          and ("params" not in obj or isinstance(obj["params"], (dict, list)))
          and set(obj) <= {"jsonrpc", "id", "method", "params"})
    if not ok:
        return Entry(echo, False, None, rpc.INVALID_REQUEST)
    return Entry(echo, not has_id, obj["method"])


def expect_line(line: bytes) -> LineExpect:
    """What the daemon must answer to one line, from the bytes alone."""
    if not line.strip():
        return LineExpect(0)
    if len(line) > rpc.MAX_MESSAGE_BYTES:
        return LineExpect(1, entries=[Entry(None, False, None, rpc.INVALID_REQUEST)])
    try:
        msg = _scrub(json.loads(line.decode("utf-8"), parse_constant=_reject))
    except (ValueError, RecursionError):
        return LineExpect(1, entries=[Entry(None, False, None, rpc.PARSE_ERROR)])
    if isinstance(msg, list):
        if not msg:
            return LineExpect(1, entries=[Entry(None, False, None, rpc.INVALID_REQUEST)])
        entries = [entry(m) for m in msg]
        return LineExpect(1 if any(not e.notification for e in entries) else 0, True, entries)
    e = entry(msg)
    return LineExpect(0 if e.notification else 1, entries=[e])


def response_problem(r: Any) -> str | None:
    """Why ``r`` is not a well-formed JSON-RPC response with a standard code (None: it is)."""
    if not isinstance(r, dict) or r.get("jsonrpc") != "2.0" or "id" not in r:
        return "not a JSON-RPC 2.0 response object"
    if set(r) - {"jsonrpc", "id", "result", "error"} or (("result" in r) == ("error" in r)):
        return "needs exactly one of result/error and nothing else"
    if "error" in r:
        err = r["error"]
        if not isinstance(err, dict) or not isinstance(err.get("message"), str) or not err["message"]:
            return "error object without a message"
        if type(err.get("code")) is not int or err["code"] not in STANDARD_CODES:
            return f"non-standard error code {err.get('code')!r}"
        if err["code"] == rpc.INTERNAL_ERROR:
            return "internal error (-32603): a bug"
    return None
