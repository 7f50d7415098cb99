"""The ``realsense`` driver: an Intel RealSense D400 camera, colour with depth aligned to it.

Light on purpose: the config schema (:mod:`.schema`) is imported at start-up
without pyrealsense2; the provider (:mod:`.provider`) imports it.
"""
