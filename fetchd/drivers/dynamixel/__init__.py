"""The ``dynamixel`` driver: X-series servos (arm, gripper, pan/tilt head), Protocol 2.0 over serial.

Light on purpose: the config schema (:mod:`.schema`) is imported at start-up
without dynamixel-sdk; the provider (:mod:`.provider`) imports it.
"""
