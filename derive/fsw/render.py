"""Jinja2 rendering of the fsw templates (``templates/fsw/``): StrictUndefined, layout only."""

from __future__ import annotations

import jinja2

from ..resources import TEMPLATES


def render(name: str, ctx: dict) -> str:
    """Render ``templates/<name>`` with ``ctx``."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)
    return env.get_template(name).render(**ctx)
