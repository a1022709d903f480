"""elsync: symbolic derivation and flight-style C generation for distributed adaptive
synchronization of uncertain Euler-Lagrange systems (Rosa, Aerospace 2020).

The API, for scripts and notebooks (the command line ``elsync`` does the same):

>>> import elsync
>>> sorted(elsync.__all__)
['System', '__version__', 'derive', 'generate', 'simulate', 'systems']
>>> der = elsync.derive("pendulum")              # dynamics, regressors, every named check
>>> der.spec.name, der.failed()
('pendulum', [])
>>> import sympy as sp
>>> th, w = sp.Symbol("th", real=True), sp.Symbol("w", real=True)
>>> a, b = sp.symbols("a b", positive=True)
>>> mine = elsync.System("my_pendulum", q=[th], qd=[w], parameters=[a, b],
...                      lagrangian=a * w**2 / 2 + b * sp.Rational(981, 100) * sp.cos(th),
...                      nominal={a: 0.25, b: 0.5})
>>> mine.n, [str(p) for p in mine.parameters]
(1, ['a', 'b'])
>>> ds = elsync.simulate("paper_mu1", overrides={"output": {"t_final": 0.5}})
>>> ds.sizes["agent"], ds.attrs["system"]
(6, 'spacecraft')

``generate(der, "out")`` publishes ``out/<system>/`` (report, self-tested C library,
manifest). The code lives in two subpackages: ``elsync.derive`` (from the Lagrangian to the
proofs and the C library; the repository's ``derive/``; the module is callable:
``elsync.derive(system)``) and ``elsync.runtime`` (simulation and campaigns on that C; the
repository's ``runtime/``): ``from elsync.derive.codegen import golden``.
"""

from __future__ import annotations

from pathlib import Path as _Path
from typing import TYPE_CHECKING, Any

# In a checkout elsync/derive and elsync/runtime are links to the top-level folders derive/ and
# runtime/ (the repository keeps its layout); an installed wheel holds them inside elsync/.
from . import derive  # callable: elsync.derive(system) derives it
from .derive.version import __version__

if TYPE_CHECKING:
    import xarray as xr

    from .derive.derivation import Derivation
    from .derive.mechanics.model import SystemSpec

__all__ = ["System", "derive", "generate", "simulate", "systems", "__version__"]


def System(*args: Any, **kwargs: Any) -> SystemSpec:  # noqa: N802 - a constructor-like factory
    """A validated system from keywords (see :func:`elsync.derive.System`)."""
    from .derive import System as _system

    return _system(*args, **kwargs)


def generate(derivation: Derivation, out: str | _Path, **kwargs: Any) -> _Path:
    """Publish ``out/<system>/`` (see :func:`elsync.derive.generate`); returns the folder."""
    from .derive import generate as _generate

    return _generate(derivation, out, **kwargs)


def simulate(scenario: Any, **kwargs: Any) -> xr.Dataset:
    """Run a scenario, return an ``xarray.Dataset`` (see :func:`elsync.runtime.api.simulate`)."""
    from .runtime.api import simulate as _simulate

    return _simulate(scenario, **kwargs)


def systems() -> list[str]:
    """The registered system names."""
    from .derive.systems import names

    return list(names())
