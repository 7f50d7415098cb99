"""The pybullet simulator driver (``[drivers] default = "sim"``).

A LoCoBot-class mobile manipulator (:mod:`.robot_model`) in a generated home
(:mod:`.world_spec`, :mod:`.world_build`), stepped in lockstep with the control
loop by :class:`~.sim_clock.SimClock`, behind the same Camera, Base, Head and
Arm interfaces as the real drivers (:mod:`.camera`, :mod:`.base`, :mod:`.head`,
:mod:`.arm`). :class:`~.truth.GroundTruth` and the ``sim_truth`` socket method
expose the true state for tests and benchmarks only.

Needs the ``sim`` extra: ``pip install 'fetchd[sim]'`` (pybullet, scikit-image,
matplotlib — the last two ship the face photos).
"""

from .provider import SimProvider

__all__ = ["SimProvider"]
