"""elsync runtime: simulate leader-follower networks of a generated system.

``scenario.load`` validates a TOML scenario, ``simulate.simulate`` integrates it in C (the
generated library plus ``csrc/elsnet.c``), ``output.write`` stores figures, NPZ and metrics;
``oracle`` is an independent NumPy/SciPy implementation of the spacecraft network.
"""
