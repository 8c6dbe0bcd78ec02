"""robocosim cosim package."""
