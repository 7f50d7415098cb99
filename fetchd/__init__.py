"""fetchd: the daemon that runs a voice-commanded mobile manipulator.

The package is layered so that mission, navigation, perception and manipulation
code depends only on the driver interfaces in :mod:`fetchd.drivers.interfaces`,
never on a concrete driver; the same code then runs on the fake drivers, in the
simulator, over emulated wires and on the robot.
"""

__version__ = "0.1.0"
