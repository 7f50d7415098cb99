"""Errors of the speech layer: audio that cannot be had, a recogniser that cannot run or answer.

They are :class:`~fetchd.errors.FetchdError`\\ s so the daemon reports them like
any refusal, with a message that says what is missing and how to get it
(install PortAudio, plug in a microphone, send text instead).
"""

from __future__ import annotations

from ..errors import FetchdError


class SpeechError(FetchdError):
    """Speech in or out failed; the message says why and what to do."""


class AudioUnavailable(SpeechError):
    """No audio input: PortAudio or sounddevice missing, or no input device."""


class BackendUnavailable(SpeechError):
    """A speech-to-text or parser backend cannot run here (its package or model is missing)."""


class RecognitionFailed(SpeechError):
    """An online recogniser did not answer or answered with an error."""
