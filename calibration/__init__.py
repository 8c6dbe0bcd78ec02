"""robocosim calibration package."""
