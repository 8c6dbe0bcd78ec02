"""Reproductions of the calibration seeds (000: KR5 + LDPSO-BT, 001: MH-series + POE + stereo)."""
