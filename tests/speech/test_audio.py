"""Audio in: WAV files of any common format to 16 kHz mono, and the microphone (a stand-in PortAudio)."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from scipy.io import wavfile

from fetchd.speech.audio import Audio, Microphone, read_wav, to_16k_mono, write_wav
from fetchd.speech.endpoint import EndpointSettings
from fetchd.speech.errors import AudioUnavailable, SpeechError


def peak_hz(audio: Audio) -> float:
    spec = np.abs(np.fft.rfft(audio.samples.astype(float)))
    return float(np.argmax(spec) * audio.rate / len(audio.samples))


@pytest.mark.parametrize("rate, dtype, channels", [(22050, np.int16, 2), (44100, np.int32, 1),
                                                   (8000, np.uint8, 1), (48000, np.float32, 2),
                                                   (16000, np.int16, 1)])
def test_wav_files_become_16k_mono(tmp_path, rate, dtype, channels):
    t = np.arange(int(0.5 * rate)) / rate
    x = 0.5 * np.sin(2 * np.pi * 440 * t)
    if dtype == np.uint8:
        data = (x * 127 + 128).astype(np.uint8)
    elif dtype == np.float32:
        data = x.astype(np.float32)
    else:
        data = (x * np.iinfo(dtype).max).astype(dtype)
    if channels == 2:
        data = np.stack([data, data], axis=1)
    p = tmp_path / "a.wav"
    wavfile.write(p, rate, data)
    a = read_wav(p)
    assert a.rate == 16000 and a.samples.dtype == np.int16 and a.samples.ndim == 1
    assert a.seconds == pytest.approx(0.5, abs=0.002)
    assert peak_hz(a) == pytest.approx(440, abs=4)
    assert np.max(np.abs(a.samples)) == pytest.approx(0.5 * 32767, rel=0.05)


def test_round_trip_and_bad_files(tmp_path):
    a = Audio(np.arange(-800, 800, dtype=np.int16))
    write_wav(tmp_path / "b.wav", a)
    assert np.array_equal(read_wav(tmp_path / "b.wav").samples, a.samples)
    (tmp_path / "c.wav").write_bytes(b"not a wav at all")
    with pytest.raises(SpeechError, match="cannot read"):
        read_wav(tmp_path / "c.wav")
    with pytest.raises(SpeechError, match="no such WAV"):
        read_wav(tmp_path / "missing.wav")
    with pytest.raises(SpeechError, match="int16"):
        Audio(np.zeros(10, np.float32))
    with pytest.raises(SpeechError, match="sample rate"):
        to_16k_mono(np.zeros(10), 0)


class FakeStream:
    """sounddevice.InputStream's shape: calls ``callback`` with blocks of a prepared signal on a thread."""

    def __init__(self, signal, samplerate, channels, dtype, blocksize, device, callback):
        self.signal, self.block, self.callback = signal, blocksize, callback
        self.stop = threading.Event()
        self.opened = dict(samplerate=samplerate, channels=channels, dtype=dtype, device=device)

    def _run(self):
        for i in range(0, len(self.signal), self.block):
            if self.stop.is_set():
                return
            chunk = self.signal[i:i + self.block].reshape(-1, 1)
            self.callback(chunk, len(chunk), None, None)

    def __enter__(self):
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(5)


class FakeSd:
    def __init__(self, signal, devices_ok=True):
        self.signal, self.devices_ok, self.streams = signal, devices_ok, []

    def query_devices(self, device=None, kind=None):
        if not self.devices_ok:
            raise ValueError("No input device matching 'usb'")
        return {"name": "fake mic", "max_input_channels": 1}

    def InputStream(self, **kw):
        s = FakeStream(self.signal, **kw)
        self.streams.append(s)
        return s


def speechlike(rng):
    quiet = lambda s: rng.standard_normal(int(s * 16000)) * 30
    t = np.arange(16000) / 16000
    voice = 6000 * np.sin(2 * np.pi * 250 * t)
    return np.concatenate([quiet(0.5), voice, quiet(3.5)]).astype(np.int16)


def test_microphone_records_a_fixed_length():
    sd = FakeSd(speechlike(np.random.default_rng(1)))
    a = Microphone(device="2", sd=sd).record(2.0)
    assert a.seconds == pytest.approx(2.0)
    assert sd.streams[0].opened == {"samplerate": 16000, "channels": 1, "dtype": "int16", "device": 2}


def test_microphone_stops_when_the_speaker_does():
    sig = speechlike(np.random.default_rng(2))
    a = Microphone(sd=FakeSd(sig)).record(5.0, EndpointSettings(end_silence=0.5))
    # 0.3 s pre-roll + 1 s voice + 0.3 s tail, not 5 s
    assert 1.4 < a.seconds < 1.8
    assert np.max(np.abs(a.samples)) > 5000


def test_microphone_at_another_rate_is_resampled():
    sig = speechlike(np.random.default_rng(3))
    a = Microphone(rate=48000, sd=FakeSd(np.repeat(sig, 3))).record(1.0)
    assert a.rate == 16000 and a.seconds == pytest.approx(1.0, abs=0.01)


def test_missing_portaudio_or_device_says_what_to_do():
    def no_portaudio():
        raise AudioUnavailable("no microphone: the PortAudio library is missing; install it "
                               "(apt install libportaudio2)")
    with pytest.raises(AudioUnavailable, match="libportaudio2"):
        Microphone(importer=no_portaudio).record(1.0)
    with pytest.raises(AudioUnavailable, match="speech.device"):
        Microphone(device="usb", sd=FakeSd(np.zeros(10, np.int16), devices_ok=False)).record(1.0)
    with pytest.raises(SpeechError, match="recording length"):
        Microphone(sd=FakeSd(np.zeros(10, np.int16))).record(0)


def test_the_real_importer_maps_a_missing_library(monkeypatch):
    import builtins
    from fetchd.speech import audio
    real = builtins.__import__

    def fake(name, *a, **kw):
        if name == "sounddevice":
            raise OSError("PortAudio library not found")
        return real(name, *a, **kw)
    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(AudioUnavailable, match="apt install libportaudio2"):
        audio._import_sounddevice()
