"""Reproductions of published calibration experiments: KR5 + LDPSO-BT, MH-series + POE + stereo."""
