"""The ``can`` driver: a differential base on two ODrive axes speaking CANSimple over python-can.

Light on purpose: the config schema (:mod:`.schema`) is imported at start-up
without python-can or cantools; the provider (:mod:`.provider`) imports them.
"""
