"""Real-time side of fetchd: the fixed-rate loop, motion safety and the stall watchdog."""
