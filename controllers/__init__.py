"""robocosim controllers package."""
