"""The ``realsense`` camera as the harness builds it: the real driver, telling the hand-over where frames are.

Why a subclass and not a wrapper: every byte of the driver's path -- the
context, the pipeline, ``rs.align``, the queue, the clock estimate, unplug
handling -- stays the driver's own. The subclass adds only what a lockstep
run needs and a real camera cannot offer: it reports each frame queued and
each frame read to the :class:`~.sim_source.FrameHandover`, and so can say
yes to ``pace_to_reader`` on the simulator's clock (on a wall clock it says
no, like the driver). While it is open it is the hand-over's receiver
(:meth:`~.sim_source.FrameHandover.attach`): without one the emulator's
frames go nowhere and hold no sim time.
"""

from __future__ import annotations

from ..drivers.realsense.camera import RealSenseCamera
from ..drivers.types import RGBDFrame
from .sim_source import FrameHandover


class LockstepRealSenseCamera(RealSenseCamera):
    """:class:`RealSenseCamera` plus the sim-time hand-over of :mod:`.sim_source`."""

    def __init__(self, *args, handover: FrameHandover, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.handover = handover
        self._attached = False

    def pace_to_reader(self, enable: bool) -> bool:
        if self.clock.realtime:
            return False
        self.handover.set_paced(enable)
        return True

    def read(self, timeout: float) -> RGBDFrame:
        self.handover.reader_done()
        frame = super().read(timeout)
        self.handover.taken()
        return frame

    def _deliver(self, *args, **kwargs) -> None:
        super()._deliver(*args, **kwargs)
        self.handover.delivered()

    def open(self) -> None:
        if not self._attached:      # before the pipeline starts, so its first frames are held for it
            self._attached = True
            self.handover.attach()
        try:
            super().open()
        except BaseException:
            self._detach()
            raise

    def close(self) -> None:
        self.handover.set_paced(False)
        super().close()
        self._detach()

    def _detach(self) -> None:
        if self._attached:
            self._attached = False
            self.handover.detach()
