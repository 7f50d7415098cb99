"""The dynamixel driver over the emulator with a kinematic plant: the rig the driver tests share.

The emulator runs on its own thread in real time (it is the far end of a real
pty), so the rig's clock is the host's monotonic clock and the plant moves on it.
"""

from __future__ import annotations

from fetchd.clock import MonotonicClock
from fetchd.drivers.dynamixel.provider import DynamixelProvider
from fetchd.hil.dynamixel_emulator import DynamixelEmulator
from fetchd.hil.dynamixel_plant import KinematicJointPlant

ARM_IDS = (1, 2, 3, 4, 5)
GRIPPER_ID, PAN_ID, TILT_ID = 6, 7, 8
ALL_IDS = (*ARM_IDS, GRIPPER_ID, PAN_ID, TILT_ID)


class EmulatedDynamixel(DynamixelProvider):
    """The real provider, on a fresh emulated bus that it owns and closes with itself."""

    def __init__(self, emulator: DynamixelEmulator, plant: KinematicJointPlant, clock, **settings) -> None:
        super().__init__({"dynamixel": {"port": emulator.port, **settings}})
        self.emulator = emulator
        self.plant = plant
        self.clock_ = clock

    def close(self) -> None:
        try:
            super().close()
        finally:
            self.emulator.close()


def emulated(seed: int = 0, start=None, max_speed: float = 6.0,
             **settings) -> tuple[EmulatedDynamixel, MonotonicClock]:
    """A fresh (provider, clock): eight servos at rest (``start`` overrides positions, rad, by id;
    ``max_speed`` caps the plant's joints whatever the profile says)."""
    clock = MonotonicClock()
    positions = {i: 0.0 for i in ALL_IDS}
    positions.update(start or {})
    plant = KinematicJointPlant(clock, positions, max_speed=max_speed)
    emulator = DynamixelEmulator(ALL_IDS, plant, seed=seed).start()
    return EmulatedDynamixel(emulator, plant, clock, **settings), clock
