"""Gain-scheduled LQR, LQI and trim-hold controllers (:mod:`.policies`)."""
