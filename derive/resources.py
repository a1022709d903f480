"""Where the shipped data live: the C templates, the scenarios and the campaigns.

In a checkout they are the top-level ``templates/``, ``scenarios/`` and ``campaigns/`` folders. A
built wheel (``pip install .``) carries them inside the package as ``derive/_data/<folder>``
(``setup.py`` copies them there at build time), so an installed elsync works outside the checkout.
The packaged copy is preferred when both exist.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The folder of shipped data ``name`` ("templates", "scenarios" or "campaigns")."""
    packaged = _PACKAGE / "_data" / name
    if packaged.is_dir():
        return packaged
    return _PACKAGE.parent / name


TEMPLATES = data_dir("templates")
SCENARIOS = data_dir("scenarios")
CAMPAIGNS = data_dir("campaigns")


def derive_hint(system: str, allow_failed: bool = False) -> str:
    """The command that derives ``system``, as this installation runs it: ``make derive
    SYSTEM=...`` in a checkout (its Makefile makes the environment), ``elsync derive ...`` for an
    installed elsync (no Makefile)."""
    if (_PACKAGE.parent / "Makefile").is_file() and not (_PACKAGE / "_data").is_dir():
        return f"`make derive SYSTEM={system}{' ALLOW_FAILED_CHECKS=1' if allow_failed else ''}`"
    return f"`elsync derive {system}{' --allow-failed-checks' if allow_failed else ''}`"
