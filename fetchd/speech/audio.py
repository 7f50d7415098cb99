"""Audio in: a WAV file or the microphone, always delivered as 16 kHz mono int16.

Every recogniser here wants the same thing (pocketsphinx's en-us model is
16 kHz; Google's v2 endpoint takes any rate but 16 kHz is its native one), so
audio is converted once, where it enters, and nothing downstream handles
rates or channel counts. The microphone goes through ``sounddevice``, which
needs the PortAudio C library: it is imported only when a microphone is
opened, so a daemon without one (text and WAV commands only) starts fine, and
a missing library or device is an :class:`~.errors.AudioUnavailable` that says
what to install or use instead.
"""

from __future__ import annotations

import io
import math
import queue
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .endpoint import Endpointer, EndpointSettings
from .errors import AudioUnavailable, SpeechError

RATE = 16000


@dataclass(frozen=True, eq=False)
class Audio:
    """Mono int16 ``samples`` at ``rate`` Hz (16 kHz once through :func:`to_16k_mono`)."""

    samples: np.ndarray
    rate: int = RATE

    def __post_init__(self) -> None:
        s = np.asarray(self.samples)
        if s.ndim != 1 or s.dtype != np.int16:
            raise SpeechError(f"audio must be 1-D int16 samples, got {s.dtype} with shape {s.shape}")
        object.__setattr__(self, "samples", s)

    @property
    def seconds(self) -> float:
        return len(self.samples) / float(self.rate)

    def raw(self) -> bytes:
        """Little-endian 16-bit PCM bytes, as the recognisers take them."""
        return self.samples.astype("<i2", copy=False).tobytes()

    def wav_bytes(self) -> bytes:
        buf = io.BytesIO()
        with wave.open(buf, "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(self.rate)
            w.writeframes(self.raw())
        return buf.getvalue()


def to_16k_mono(samples: np.ndarray, rate: int) -> Audio:
    """Any PCM array (int or float, 1-D or frames × channels) as 16 kHz mono int16."""
    x = np.asarray(samples)
    if x.ndim not in (1, 2):
        raise SpeechError(f"audio must be samples or frames × channels, got shape {x.shape}")
    if not isinstance(rate, (int, np.integer)) or rate <= 0:
        raise SpeechError(f"sample rate must be a positive whole number of Hz, got {rate!r}")
    f = _as_float(x)            # scaled by the sample type first, then the channels averaged
    if f.ndim == 2:
        f = f.mean(axis=1)
    if rate != RATE:
        from scipy.signal import resample_poly
        g = math.gcd(int(rate), RATE)
        f = resample_poly(f, RATE // g, int(rate) // g)
    return Audio(np.clip(np.round(f * 32767.0), -32768, 32767).astype(np.int16), RATE)


def _as_float(x: np.ndarray) -> np.ndarray:
    """Samples scaled to [-1, 1] floats by their type (uint8 WAV is offset by 128)."""
    if x.dtype == np.uint8:
        return (x.astype(np.float64) - 128.0) / 128.0
    if np.issubdtype(x.dtype, np.integer):
        return x.astype(np.float64) / float(-np.iinfo(x.dtype).min)
    if np.issubdtype(x.dtype, np.floating):
        return x.astype(np.float64)
    raise SpeechError(f"audio samples must be integers or floats, got {x.dtype}")


def read_wav(path: str | Path) -> Audio:
    """A WAV file (PCM 8/16/24/32-bit or float, any rate, any channels) as 16 kHz mono int16."""
    from scipy.io import wavfile
    p = Path(path)
    try:
        rate, data = wavfile.read(p)
    except FileNotFoundError:
        raise SpeechError(f"no such WAV file: {p}") from None
    except (ValueError, OSError) as exc:
        raise SpeechError(f"cannot read {p} as a WAV file ({exc}); give a PCM or float .wav") from None
    if data.size == 0:
        raise SpeechError(f"{p} holds no audio")
    return to_16k_mono(data, int(rate))


def write_wav(path: str | Path, audio: Audio) -> None:
    Path(path).write_bytes(audio.wav_bytes())


def _import_sounddevice() -> Any:
    try:
        import sounddevice
    except OSError as exc:   # sounddevice raises OSError when the PortAudio library is absent
        raise AudioUnavailable(f"no microphone: the PortAudio library is missing ({exc}); install it "
                               "(apt install libportaudio2), or send a WAV file or text instead") from None
    except ImportError:
        raise AudioUnavailable("no microphone: the sounddevice package is not installed "
                               "(pip install 'fetchd[speech]'), or send a WAV file or text instead") from None
    return sounddevice


class Microphone:
    """Records from an input device, for a fixed time or until the speaker falls silent.

    ``sd`` is the ``sounddevice`` module (imported on first use; tests pass a
    stand-in with the same ``InputStream``/``query_devices`` shape).
    """

    def __init__(self, device: str | int | None = None, rate: int = RATE, block_ms: int = 30,
                 sd: Any = None, importer: Callable[[], Any] = _import_sounddevice) -> None:
        self.device = _device_arg(device)
        self.rate = int(rate)
        self.block = max(1, int(self.rate * block_ms / 1000))
        self._sd = sd
        self._importer = importer

    def _module(self) -> Any:
        if self._sd is None:
            self._sd = self._importer()
        return self._sd

    def check(self) -> str:
        """The input device's name, or :class:`AudioUnavailable` naming what is wrong."""
        sd = self._module()
        try:
            info = sd.query_devices(self.device, kind="input")
        except Exception as exc:   # PortAudioError, ValueError: no such device / no input device
            raise AudioUnavailable(f"no microphone: {exc}; name one with speech.device (see "
                                   "`python -m sounddevice`), or send a WAV file or text instead") from None
        return str(info.get("name", self.device)) if isinstance(info, dict) else str(info)

    def record(self, seconds: float, endpoint: EndpointSettings | None = None) -> Audio:
        """Up to ``seconds`` of audio; with ``endpoint``, from just before speech to its end."""
        if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and 0 < seconds <= 600):
            raise SpeechError(f"recording length must be in (0, 600] s, got {seconds!r}")
        sd = self._module()
        self.check()
        blocks: queue.Queue = queue.Queue()

        def callback(indata, frames, time_info, status):   # PortAudio's thread
            blocks.put(np.array(indata[:, 0] if np.ndim(indata) == 2 else indata, dtype=np.int16))

        total = int(seconds * self.rate)
        ep = Endpointer(endpoint, self.rate) if endpoint is not None else None
        got: list[np.ndarray] = []
        n = 0
        try:
            stream = sd.InputStream(samplerate=self.rate, channels=1, dtype="int16", blocksize=self.block,
                                    device=self.device, callback=callback)
        except Exception as exc:
            raise AudioUnavailable(f"cannot open the microphone at {self.rate} Hz: {exc}; set "
                                   "speech.sample_rate to one it supports") from None
        with stream:
            while n < total:
                try:
                    b = blocks.get(timeout=max(1.0, 4 * self.block / self.rate))
                except queue.Empty:
                    raise AudioUnavailable("the microphone stopped delivering audio") from None
                b = b[:total - n]
                got.append(b)
                n += len(b)
                if ep is not None and ep.feed(b):
                    break
        samples = np.concatenate(got) if got else np.zeros(0, np.int16)
        if ep is not None:
            samples = ep.trim(samples)
        return to_16k_mono(samples, self.rate)


def _device_arg(device: str | int | None) -> str | int | None:
    if device is None or device == "":
        return None
    if isinstance(device, str) and device.strip().isdigit():
        return int(device)
    return device
