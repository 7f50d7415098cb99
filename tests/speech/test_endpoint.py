"""Energy end-pointing on synthetic audio: where speech starts and ends, and what does not count."""

from __future__ import annotations

import numpy as np
import pytest

from fetchd import config
from fetchd.speech.endpoint import Endpointer, EndpointSettings, level_db

RATE = 16000


def tone(seconds, db, rng, f=300.0):
    """A voice-band 'utterance': a tone plus a little noise at about ``db`` dBFS."""
    t = np.arange(int(seconds * RATE)) / RATE
    amp = 32768 * 10 ** (db / 20) * np.sqrt(2)
    return amp * np.sin(2 * np.pi * f * t) + rng.standard_normal(len(t)) * amp * 0.05


def room(seconds, db, rng):
    return rng.standard_normal(int(seconds * RATE)) * 32768 * 10 ** (db / 20)


def signal(*parts):
    return np.clip(np.concatenate(parts), -32768, 32767).astype(np.int16)


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_finds_start_and_end_of_speech(rng):
    x = signal(room(0.6, -60, rng), tone(1.2, -20, rng) + room(1.2, -60, rng), room(2.0, -60, rng))
    ep = Endpointer(EndpointSettings(), RATE)
    assert ep.feed(x)
    assert ep.state == "done"
    assert abs(ep.start / RATE - 0.6) < 0.05
    assert abs(ep.end / RATE - 1.8) < 0.05
    cut = ep.trim(x)
    # pre-roll before, 0.3 s after, and not the rest of the silence
    assert abs(len(cut) / RATE - (0.3 + 1.2 + 0.3)) < 0.1


def test_blocks_of_any_size_give_the_same_answer(rng):
    x = signal(room(0.5, -55, rng), tone(1.0, -25, rng), room(1.5, -55, rng))
    whole = Endpointer(rate=RATE)
    whole.feed(x)
    pieces = Endpointer(rate=RATE)
    sizes = rng.integers(1, 900, size=400)
    i = 0
    for n in sizes:
        if pieces.feed(x[i:i + n]):
            break
        i += n
    assert (pieces.start, pieces.end) == (whole.start, whole.end)


def test_a_click_is_not_speech_and_a_short_pause_does_not_end_it(rng):
    s = EndpointSettings(min_speech=0.15, end_silence=0.8)
    click = signal(room(0.5, -60, rng), tone(0.06, -10, rng), room(1.0, -60, rng))
    ep = Endpointer(s, RATE)
    assert not ep.feed(click) and ep.state == "waiting" and ep.start is None
    assert len(ep.trim(click)) == len(click)           # no speech: everything is kept
    paused = signal(room(0.5, -60, rng), tone(0.5, -20, rng), room(0.5, -60, rng), tone(0.5, -20, rng),
                    room(0.5, -60, rng))
    ep = Endpointer(s, RATE)
    assert not ep.feed(paused) and ep.state == "speech"
    assert ep.feed(signal(room(0.5, -60, rng))) and abs(ep.end / RATE - 2.0) < 0.05


def test_quiet_room_noise_never_counts_as_speech(rng):
    # 20 dB above a -90 dBFS floor is still below min_level_db
    x = signal(room(0.5, -90, rng), tone(1.0, -70, rng), room(1.0, -90, rng))
    ep = Endpointer(EndpointSettings(min_level_db=-50), RATE)
    ep.feed(x)
    assert ep.start is None


def test_noise_floor_follows_a_louder_room(rng):
    x = signal(room(1.0, -45, rng), tone(1.0, -20, rng) + room(1.0, -45, rng), room(1.5, -45, rng))
    ep = Endpointer(rate=RATE)
    assert ep.feed(x)
    assert -50 < ep.floor < -40
    assert abs(ep.start / RATE - 1.0) < 0.05


def test_level_and_settings():
    assert level_db(np.zeros(100, np.int16)) == -120.0
    assert level_db(np.full(100, 32767, np.int16)) == pytest.approx(0.0, abs=0.01)
    with pytest.raises(ValueError, match="stop_db"):
        EndpointSettings(start_db=5, stop_db=8)
    cfg = config.merge(config.defaults(), {"speech": {"end_silence": 1.5, "frame_ms": 20}})
    s = EndpointSettings.from_config(cfg)
    assert (s.end_silence, s.frame_ms) == (1.5, 20)
