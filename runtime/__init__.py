"""elsync runtime: simulate leader-follower networks of a generated system.

``simulate(scenario)`` (runtime.api) runs a scenario and returns an ``xarray.Dataset``.
Underneath: ``scenario.load`` / ``scenario.from_dict`` validate a scenario,
``simulate.simulate`` integrates it in C (the generated library plus ``csrc/elsnet.c``) and
returns a ``simulate.Result``, ``output.write`` stores figures, NPZ and metrics;
``oracle`` is an independent NumPy/SciPy implementation of the spacecraft network.
"""

# Bound after the submodule runtime.simulate is imported: the package's ``simulate`` is the API
# function, not that module.
from .api import simulate, to_dataset

__all__ = ["simulate", "to_dataset"]
