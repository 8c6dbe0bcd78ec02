"""robocosim fmus package."""
