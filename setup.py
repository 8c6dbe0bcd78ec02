"""setuptools hook (the metadata is in pyproject.toml): the wheel carries the example configs.

``configs/`` lives at the top of the repository, where the docs' commands name it; the wheel
gets a copy as ``cosim/example_configs/`` (``robocosim examples DIR`` writes it out again).
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

CONFIGS = Path(__file__).resolve().parent / "configs"


class BuildPyWithExamples(build_py):
    """``build_py`` that also copies ``configs/**/*.toml`` to ``cosim/example_configs/``."""

    def run(self):
        super().run()
        dest = Path(self.build_lib) / "cosim" / "example_configs"
        for src in sorted(CONFIGS.rglob("*.toml")):
            target = dest / src.relative_to(CONFIGS)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, target)


setup(cmdclass={"build_py": BuildPyWithExamples})
