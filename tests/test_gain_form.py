"""derive.mechanics.gain_form: the form of the K_tau gain Lambda, declared by a system and read by
the prover, the code generator (layout.json, C gain check) and the runtime."""

from __future__ import annotations

import pytest
import sympy as sp

from elsync.derive import System, systems
from elsync.derive.errors import SystemDefinitionError
from elsync.derive.mechanics import gain_form
from elsync.derive.mechanics.gain_form import UnknownGainFormError
from elsync.derive.proofs import lyapunov


def test_forms_and_unknown_form() -> None:
    assert gain_form.FORMS == ("diagonal", "scalar") and gain_form.DEFAULT == "diagonal"
    assert gain_form.check("scalar") == "scalar"
    for bad in ("Scalar", "", None, 1):
        with pytest.raises(UnknownGainFormError, match="known forms: diagonal, scalar"):
            gain_form.check(bad)


def test_lambda_symbols_per_form() -> None:
    diag = gain_form.lambda_symbols("diagonal", 3)
    assert diag.shape == (3, 1) and len(set(diag)) == 3
    assert all(s.is_positive for s in diag)
    scalar = gain_form.lambda_symbols("scalar", 3)
    assert scalar.shape == (3, 1) and len(set(scalar)) == 1
    assert sp.diag(*scalar) == scalar[0] * sp.eye(3)
    with pytest.raises(UnknownGainFormError):
        gain_form.lambda_symbols("block", 3)


def test_violation_names_the_entry() -> None:
    assert gain_form.violation("diagonal", [1.0, 2.0, 3.0]) is None
    assert gain_form.violation("scalar", [2.0, 2.0, 2.0]) is None
    why = gain_form.violation("scalar", [1.0, 1.0, 1.5])
    assert why is not None and "entry 2" in why and "lambda I" in why
    assert gain_form.violation("scalar", [1.0, 1.0 + 1e-15, 1.0]) is not None  # exact


def test_systems_declare_their_form() -> None:
    assert systems.load("spacecraft").lambda_form == "diagonal"
    assert systems.load("pendulum").lambda_form == "diagonal"
    assert systems.load("spacecraft_full").lambda_form == "scalar"


def _pendulum(**kw: object):
    th, w = sp.Symbol("th", real=True), sp.Symbol("w", real=True)
    a, b = sp.symbols("a b", positive=True)
    return System("my_pendulum", q=[th], qd=[w], parameters=[a, b],
                  lagrangian=a * w**2 / 2 + b * sp.cos(th), nominal={a: 1, b: 2}, **kw)


def test_system_api_and_bad_declaration() -> None:
    assert _pendulum().lambda_form == "diagonal"
    assert _pendulum(lambda_form="scalar").lambda_form == "scalar"
    with pytest.raises(SystemDefinitionError, match="LAMBDA_FORM.*'diagonal', 'scalar'"):
        _pendulum(lambda_form="identity")


def test_prover_refuses_an_unknown_form(derived) -> None:
    der = derived("spacecraft")
    regs = {k: der.regressors[k] for k in ("M", "C", "G")}
    with pytest.raises(UnknownGainFormError):
        lyapunov.theorem_1_pair(der.own, regs, "full", "identity")


def test_runtime_reads_the_form_from_layout(tmp_path) -> None:
    """layout.json gains[lambda].form: read by the runtime; absent -> diagonal; unknown -> a
    typed error naming the item."""
    import json

    from elsync.runtime.errors import SystemNotFoundError
    from elsync.runtime.system import ROOT, load_system

    lay = json.loads((ROOT / "generated" / "spacecraft" / "layout.json").read_text())
    lam = next(g for g in lay["gains"] if g["name"] == "Lambda")
    assert lam["form"] == "diagonal"
    for form, want in (("scalar", "scalar"), (None, "diagonal"), ("block", None)):
        if form is None:
            lam.pop("form", None)
        else:
            lam["form"] = form
        folder = tmp_path / str(form)
        folder.mkdir()
        (folder / "layout.json").write_text(json.dumps(lay))
        if want is None:
            with pytest.raises(SystemNotFoundError, match=r"gains\.lambda\.form"):
                load_system(folder)
        else:
            assert load_system(folder).lambda_form == want
