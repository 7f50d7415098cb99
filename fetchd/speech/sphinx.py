"""Offline speech-to-text: pocketsphinx's decoder with the command grammar, used directly.

Why directly and not through ``speechrecognition``'s ``recognize_sphinx``: that
rebuilds the decoder on every call, and with pocketsphinx 5 its grammar cache
breaks on the second call (/work/shared/notes/voice-grasp.md). One
``Decoder`` is built at start-up with the grammar from
:mod:`.grammar` and reused: loading takes ~0.4 s, a 5 s utterance decodes in
0.2–0.3 s.

A name the dictionary lacks is given a pronunciation when it is two dictionary
words run together (a name such as "bobjo" is said as "bob" + "jo"); otherwise it is left out of
the grammar and listed in :attr:`SphinxBackend.unspeakable`. Pocketsphinx's
posterior is not a usable confidence on a grammar search (0.03 for a right
"put the cup in the banana bin"), so transcripts carry none; the grammar and
the parser's validation guard instead.
"""

from __future__ import annotations

import logging
import os
import time
from typing import TYPE_CHECKING, Any

from .audio import Audio
from .backend import SpeechToText, Transcript
from .endpoint import Endpointer, EndpointSettings
from .errors import BackendUnavailable, SpeechError
from .grammar import Grammar, build_grammar

if TYPE_CHECKING:
    from ..mission.vocabulary import Vocabulary

log = logging.getLogger(__name__)
_SEARCH = "fetchd"
#: most HMMs active per frame: bounds the decode time of noise the grammar cannot explain (pocketsphinx's
#: default 30000 let 3 s of room tone after a command take 20 s on a loaded machine; 3000 loses nothing
#: on the benchmark's commands)
MAX_HMM_PER_FRAME = 3000


def _pocketsphinx() -> Any:
    try:
        import pocketsphinx
    except ImportError:
        raise BackendUnavailable("the pocketsphinx backend needs the pocketsphinx package "
                                 "(pip install 'fetchd[speech]')") from None
    return pocketsphinx


class SphinxBackend(SpeechToText):
    """pocketsphinx with a JSGF grammar made from the vocabulary; one decoder, reused."""

    name = "pocketsphinx"

    def __init__(self, vocab: "Vocabulary", model_dir: str | None = None, dict_path: str | None = None,
                 max_tag_number: int = 20, endpoint: EndpointSettings | None = EndpointSettings()) -> None:
        ps = _pocketsphinx()
        base = ps.get_model_path()
        hmm = model_dir or os.path.join(base, "en-us", "en-us")
        dic = dict_path or os.path.join(base, "en-us", "cmudict-en-us.dict")
        for what, path in (("acoustic model directory", hmm), ("dictionary", dic)):
            if not os.path.exists(path):
                raise BackendUnavailable(f"pocketsphinx {what} {path} does not exist "
                                         "(speech.sphinx_model / speech.sphinx_dict)")
        try:
            # lm=None: no language model (loading the 27 MB general one would be wasted)
            self._decoder = ps.Decoder(hmm=hmm, dict=dic, lm=None, maxhmmpf=MAX_HMM_PER_FRAME,
                                       loglevel="FATAL")
        except Exception as exc:
            raise BackendUnavailable(f"pocketsphinx could not load {hmm} / {dic}: {exc}") from None
        self.grammar: Grammar = build_grammar(vocab, self._known, max_tag_number=max_tag_number)
        self.unspeakable = self.grammar.dropped
        if self.unspeakable:
            log.warning("pocketsphinx cannot say %s (not in its dictionary): type these instead",
                        ", ".join(repr(p) for p in self.unspeakable))
        try:
            self._decoder.add_jsgf_string(_SEARCH, self.grammar.text)
            self._decoder.activate_search(_SEARCH)
        except Exception as exc:
            raise BackendUnavailable(f"pocketsphinx refused the command grammar: {exc}") from None
        self.endpoint = endpoint
        self._closed = False

    def _known(self, word: str) -> bool:
        """Whether ``word`` can be spoken: in the dictionary, or added as two dictionary words joined."""
        d = self._decoder
        if d.lookup_word(word) is not None:
            return True
        for i in range(2, len(word) - 1):
            a, b = d.lookup_word(word[:i]), d.lookup_word(word[i:])
            if a is not None and b is not None:
                d.add_word(word, f"{a} {b}", False)
                return True
        return False

    def transcribe(self, audio: "Audio") -> Transcript:
        if self._closed:
            raise SpeechError("the pocketsphinx backend is closed")
        if audio.rate != 16000:
            raise SpeechError(f"pocketsphinx needs 16 kHz audio, got {audio.rate} Hz (use audio.to_16k_mono)")
        t0 = time.perf_counter()
        speech = self._speech(audio)
        d = self._decoder
        d.start_utt()
        try:
            d.process_raw(speech.raw(), full_utt=True)
        finally:
            d.end_utt()
        hyp = d.hyp()
        text = " ".join(hyp.hypstr.split()) if hyp is not None else ""
        return Transcript(text, None, self.name, time.perf_counter() - t0, audio.seconds)

    def _speech(self, audio: Audio) -> Audio:
        """The utterance without the silence around it (the recording as it is if no speech is found).

        A grammar search spends its time trying to explain room tone as words; a
        WAV file or a fixed-length recording has seconds of it.
        """
        if self.endpoint is None:
            return audio
        ep = Endpointer(self.endpoint, audio.rate)
        ep.feed(audio.samples)
        return Audio(ep.trim(audio.samples), audio.rate)

    def close(self) -> None:
        self._closed = True
