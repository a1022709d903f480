"""Packaging hook: ship the top-level ``templates/``, ``scenarios/`` and ``campaigns/`` inside
the package.

The checkout keeps them at the top level (the project's layout); a built wheel carries copies as
``elsync/derive/_data/<folder>``, which ``elsync.derive.resources`` finds first.
Everything else is declared in pyproject.toml.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

DATA = {"templates": "**/*.jinja", "scenarios": "*.toml", "campaigns": "*.toml"}


class BuildPyWithData(build_py):
    """build_py that also copies the shipped data folders into ``derive/_data``."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the checkout's folders
        here = Path(__file__).resolve().parent
        for folder, pattern in DATA.items():
            dest = Path(self.build_lib) / "elsync" / "derive" / "_data" / folder
            if dest.exists():
                shutil.rmtree(dest)
            dest.mkdir(parents=True)
            for f in sorted((here / folder).glob(pattern)):
                rel = f.relative_to(here / folder)
                (dest / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, dest / rel)


setup(cmdclass={"build_py": BuildPyWithData})
