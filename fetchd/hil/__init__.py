"""Hardware in the loop: the real drivers against the simulator through emulated devices.

The driver code runs byte for byte as on the robot; only the far end of each
wire is simulated: an ODrive emulator on a CAN bus, a Dynamixel emulator on a
pseudo-terminal and a librealsense software device, each fed by the pybullet
world. ``--driver hil`` runs the full daemon this way; ``fetchd hil run``
drives scripted scenarios (with injectable wire faults) against it.
"""
