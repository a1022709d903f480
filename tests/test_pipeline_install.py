"""A non-editable ``pip install .`` into a fresh venv outside the checkout derives and generates a
user's system in a user's folder and simulates it: templates and scenarios ship as package data.

Bounded: the venv reuses this environment's installed dependencies through a ``.pth`` file and
installs elsync with ``--no-deps --no-build-isolation`` (no index needed).
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("elsync", "derive", "runtime", "templates", "scenarios", "campaigns",
           "pyproject.toml", "setup.py", "MANIFEST.in", "README.md")

USER_SYSTEM = """
import sympy as sp
DESCRIPTION = "a user's cart on a spring, unknown mass and stiffness"
q = (sp.Symbol("x", real=True),)
qd = (sp.Symbol("v", real=True),)
parameters = sp.symbols("m k", positive=True)
lagrangian = parameters[0] * qd[0] ** 2 / 2 - parameters[1] * q[0] ** 2 / 2
nominal = {parameters[0]: 2, parameters[1]: 5}
LABELS = {"q": ["position"], "qd": ["velocity"]}
UNITS = {"q": ["m"], "qd": ["m/s"]}
"""

NOTEBOOK = """
import sympy as sp
from elsync import derive
from elsync.derive import System, derive as derive_system, generate
from elsync.derive.resources import SCENARIOS, TEMPLATES

th, w = sp.Symbol("th", real=True), sp.Symbol("w", real=True)
a, b = sp.symbols("a b", positive=True)
pend = System("nb_pendulum", q=[th], qd=[w], parameters=[a, b],
              lagrangian=a * w**2 / 2 + b * sp.Rational(981, 100) * sp.cos(th),
              nominal={a: 0.25, b: 0.5}, labels={"q": ["angle"], "qd": ["rate"]},
              units={"q": ["rad"], "qd": ["rad/s"]})
der = derive_system(pend)
folder = generate(der, "nb_out")

import tomllib
from elsync import runtime
from elsync.runtime import simulate
raw = tomllib.loads((SCENARIOS / "pendulum_network.toml").read_text())
raw["system"] = "nb_out/nb_pendulum"
raw["output"]["t_final"] = 2.0
raw["metrics"]["window"] = 1.0
for agent in raw["agents"]:
    agent["params"] = [0.25, 0.5]
ds = simulate(raw, name="nb_network", generated=folder)  # the library the notebook made
print("SIM", runtime.__file__, ds.attrs["system"], ds.sizes["agent"],
      ds.axis.values.tolist(), ds.attrs["q_labels"], bool(abs(ds.tau).max() <= 5.0))
print(derive.__file__)
print(TEMPLATES)
print(SCENARIOS)
print(folder)
"""


def _run(cmd: list, cwd: Path, env: dict) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, f"{cmd}\n{res.stdout}\n{res.stderr}"
    return res


def test_installed_elsync_derives_and_generates_a_users_system(tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    for name in SHIPPED:
        item = ROOT / name
        if item.is_dir():
            shutil.copytree(item, src / name, symlinks=True,  # elsync/derive: a link, as in git
                            ignore=shutil.ignore_patterns("__pycache__", "_data", "*.egg-info"))
        else:
            shutil.copy2(item, src / name)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    purelib = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()"
                                   "['purelib'])"], capture_output=True, text=True,
                                  check=True).stdout.strip())
    (purelib / "_elsync_test_deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")  # the installed runtime's build cache
    _run([sys.executable, "-m", "pip", "--python", py, "install", "--quiet", "--no-deps",
          "--no-build-isolation", "--no-index", src], tmp_path, env)
    shutil.rmtree(src)  # nothing may be read from the source tree any more
    # one package at the top level of site-packages, nothing else of ours
    top = sorted(p.name for p in purelib.iterdir() if p.name != "_elsync_test_deps.pth")
    assert [t for t in top if not t.endswith(".dist-info")] == ["elsync"], top
    assert (purelib / "elsync" / "derive" / "codegen" / "golden.py").is_file()
    assert (purelib / "elsync" / "runtime" / "csrc" / "config.def").is_file()

    user = tmp_path / "user"
    user.mkdir()
    (user / "my_cart.py").write_text(USER_SYSTEM)
    res = _run([venv / "bin" / "elsync", "derive", "my_cart.py", "--out", "gen", "--no-codegen"],
               user, env)
    assert "my_cart: derived and checked" in res.stdout
    data = json.loads((user / "gen" / "my_cart" / "manifest.json").read_text())
    assert data["complete"] is True and "system:my_cart.py" in data["inputs"]
    assert any(k.startswith("templates/") for k in data["inputs"])

    hint = _run([py, "-c", "from elsync.derive.resources import derive_hint; "
                 "print(derive_hint('my_cart', True))"], user, env).stdout.strip()
    assert hint == "`elsync derive my_cart --allow-failed-checks`"  # no Makefile installed

    (user / "notebook.py").write_text(NOTEBOOK)
    res = _run([py, "notebook.py"], user, env)
    package, templates, scenarios, folder = res.stdout.split()[-4:]
    sim = next(line.split() for line in res.stdout.splitlines() if line.startswith("SIM "))
    assert sim[1].startswith(str(purelib)), sim  # the installed runtime simulated it
    assert sim[2:] == ["nb_pendulum", "5", "['th']", "['angle']", "True"], sim
    assert (tmp_path / "cache" / "elsync" / "runtime").is_dir()  # built outside the checkout
    assert package.startswith(str(purelib)), package  # the installed copy, not the checkout
    assert Path(templates) == Path(purelib) / "elsync" / "derive" / "_data" / "templates"
    assert (Path(scenarios) / "paper_mu1.toml").is_file()
    assert sorted(p.name for p in (Path(scenarios).parent / "campaigns").glob("*.toml"))
    assert (Path(templates) / "system.c.jinja").is_file()
    out = user / "nb_out" / "nb_pendulum"
    assert Path(folder) == Path("nb_out") / "nb_pendulum"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["library"] == "generated" and manifest["complete"] is True
    assert "system:definition" in manifest["inputs"]
    assert (out / "nb_pendulum.c").is_file() and (out / "nb_pendulum.h").is_file()
