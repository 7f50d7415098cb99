"""Building the mission runner when the daemon starts: its vocabulary, voice and ears.

What the robot can be asked for is read when a request comes, not at start-up:
the detector's graspable classes, the people in the face sets *now* (an
enrolment takes effect in a running daemon), and the tag bins. Spoken replies
go through espeak-ng where it exists (``speech.replies``), else to the log only;
listening needs the ``speech`` extra, and without it ``listen`` says so while
``fetch`` and ``command`` work.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Callable, Mapping

from ..mission.runner import MissionRunner

log = logging.getLogger(__name__)


def make_mission(config: Mapping[str, Any], robot, navigator, manipulator, perception, events,
                 detector_names: Callable[[], tuple[str, ...]]) -> MissionRunner:
    from ..mission.vocabulary import Vocabulary

    def vocabulary():
        faces = getattr(perception, "faces", None)
        people = tuple(faces.known.people) if faces is not None else ()
        names = detector_names() or None
        return Vocabulary.from_config(config, face_names=people, class_names=names)

    runner = MissionRunner(config, robot, navigator, manipulator, perception, events,
                           Path(config["daemon"]["state_dir"]), vocabulary, _voice(config), _ears(config))
    _faces_on_demand(perception, runner, navigator)
    return runner


def _faces_on_demand(perception, runner: MissionRunner, navigator) -> None:
    """Recognise faces at full rate only while a person is looked for: the mission's person
    search, or any navigator job whose target is a person (``fetchctl approach person:NAME``);
    see :mod:`fetchd.perception.face_demand` for why."""
    faces = getattr(perception, "faces", None)
    if faces is None:
        return
    from ..perception.face_demand import FacesOnDemand
    from ..targets import Kind

    def wanted() -> bool:          # on the perception thread, every frame: no status() dicts here
        if runner.effects.person_wanted():
            return True
        target = navigator.target()
        return target is not None and target.kind is Kind.PERSON

    perception.faces = FacesOnDemand(faces, wanted)


def _voice(config: Mapping[str, Any]) -> Callable[[str], None]:
    try:
        from ..speech.replies import Speaker
        speaker = Speaker.from_config(config)
    except Exception as exc:            # no espeak-ng, a bad tts_command: replies go to the log
        log.info("spoken replies are off: %s", exc)
        speaker = None

    def say(text: str) -> None:
        log.info("mission says: %s", text)
        if speaker is not None:
            speaker.say(text)
    return say


def _ears(config: Mapping[str, Any]):
    """vocabulary -> :class:`~fetchd.speech.listen.Listener`, rebuilt only when the vocabulary
    changes (the offline recogniser's grammar is made from it); None without the speech extra."""
    try:
        import pocketsphinx  # noqa: F401  (the default backend's package)
    except ImportError:
        if config["speech"]["backend"] == "pocketsphinx":
            log.info("listening is off: pocketsphinx is not installed (the 'speech' extra); "
                     "fetch and command still work")
            return None
    from ..speech.listen import Listener
    cache: dict = {}

    def listener(vocab):
        if cache.get("vocab") != vocab:
            old = cache.get("listener")
            if old is not None:
                old.close()
            cache.update(vocab=vocab, listener=Listener(config, vocab))
        return cache["listener"]
    return listener
