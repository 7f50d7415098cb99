"""The ``[speech]`` config section, owned by :mod:`fetchd.speech` (imports nothing heavy).

LISTEN in one place: where audio comes from (microphone, how long, when to
stop), which recogniser turns it into words, which parser turns the words into
a command, and whether the robot answers aloud. Kept free of numpy and the
recognisers so the schema (validation, ``fetchd config-defaults``, the README
table) is complete without them.
"""

from __future__ import annotations

from ..config import Field, boolean, integer, number, one_of, string, register_section

SECTION = "speech"
FIELDS: dict[str, Field] = {
    # -- recogniser and parser
    "backend": Field("pocketsphinx", one_of("pocketsphinx", "google"),
                     "speech-to-text: 'pocketsphinx' (offline; a JSGF grammar made at start-up from the graspable "
                     "classes, enrolled faces and tag destinations) or 'google' (online Google Speech, the "
                     "reference design's)"),
    "parser": Field("rules", one_of("rules", "gemini"),
                    "transcript to command: 'rules' (offline) or 'gemini' (online, google-genai with a JSON "
                    "schema); every parse is validated against what the robot knows"),
    "min_confidence": Field(0.5, number(0.0, 1.0), "a transcript whose recogniser confidence is below this is "
                            "refused with LOW_CONFIDENCE (pocketsphinx reports none: its grammar and the "
                            "parser's validation do that job)"),
    "language": Field("en-US", string(False), "recognition language (RFC 5646) for the online backends; "
                      "the offline grammar is English"),
    "sphinx_model": Field("", string(), "pocketsphinx acoustic model directory (empty: the en-us model bundled "
                          "with pocketsphinx)"),
    "sphinx_dict": Field("", string(), "pronunciation dictionary (empty: the bundled cmudict-en-us); a name "
                         "not in it, nor made of two words in it, cannot be spoken, only typed (logged at start)"),
    "max_tag_number": Field(20, integer(0, 999), "the offline grammar can hear tag numbers 0 to this (and every "
                            "destination's id); larger ids can still be typed"),
    "google_key": Field("", string(), "Google Speech API key (empty: the environment variable google_key_env, "
                        "else speechrecognition's shared test key, which Google may revoke)"),
    "google_key_env": Field("FETCHD_GOOGLE_SPEECH_KEY", string(), "environment variable holding the Google "
                            "Speech key when google_key is empty"),
    "google_endpoint": Field("http://www.google.com/speech-api/v2/recognize", string(False),
                             "Google Speech v2 endpoint (tests point it at a local stub)"),
    "online_timeout": Field(10.0, number(0.5, 120.0), "seconds an online recogniser or parser may take to "
                            "answer"),
    "gemini_model": Field("gemini-2.5-flash", string(False), "Gemini model the 'gemini' parser asks"),
    "gemini_key": Field("", string(), "Gemini API key (empty: the environment variable gemini_key_env)"),
    "gemini_key_env": Field("GEMINI_API_KEY", string(), "environment variable holding the Gemini key when "
                            "gemini_key is empty"),
    "gemini_base_url": Field("", string(), "Gemini API base URL (empty: Google's; tests point it at a local "
                             "stub)"),
    # -- the microphone
    "device": Field("", string(), "input device, by PortAudio name (a unique part of it) or index (empty: the "
                    "system default)"),
    "sample_rate": Field(16000, integer(8000, 192000), "rate the microphone is opened at (audio is resampled "
                         "to 16 kHz mono for recognition)"),
    "record_seconds": Field(5.0, number(0.5, 60.0), "longest recording `listen` makes (its default length "
                            "when end-pointing is off)"),
    "endpointing": Field(True, boolean, "stop recording after the speaker falls silent (energy-based), "
                         "instead of always recording record_seconds"),
    "frame_ms": Field(30, integer(10, 100), "end-pointing frame length, ms"),
    "start_db": Field(10.0, number(1.0, 60.0), "a frame this many dB above the noise floor is speech"),
    "stop_db": Field(6.0, number(0.0, 60.0), "after speech, frames less than this many dB above the noise "
                     "floor are silence"),
    "min_level_db": Field(-50.0, number(-120.0, 0.0), "speech must also be louder than this, dBFS (so a "
                          "silent room's tiny noise floor does not make every click speech)"),
    "min_speech": Field(0.15, number(0.0, 5.0), "seconds of speech frames before speech counts as started"),
    "end_silence": Field(0.8, number(0.1, 10.0), "seconds of silence after speech that end the recording"),
    "pre_roll": Field(0.3, number(0.0, 2.0), "seconds kept before the detected start of speech"),
    # -- replies
    "replies": Field(True, boolean, "speak replies ('Bringing the banana to Alice', 'I could not find a cup') "
                     "when the tts_command exists"),
    "tts_command": Field("espeak-ng -v en-us -s 165", string(), "text-to-speech command; the reply is added as "
                         "its last argument (no shell)"),
    "reply_queue": Field(4, integer(1, 100), "replies waiting to be spoken; when full the oldest is dropped"),
}

register_section(SECTION, FIELDS, __name__)
