"""Every make variable a user can set reaches the shell as one single-quoted word (issue 21):
each target of the Makefiles is dry-run (``make -n``) with each variable set to shell payloads,
on the command line and in the environment. Nothing may run (``$(shell ...)`` is expanded even
by a dry run) and every printed occurrence of a payload must lie inside single quotes, so the
recipe, once run, passes it as data."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAKEFILES = [ROOT / "Makefile", *sorted((ROOT / "mk").glob("*.mk"))]
TARGET = re.compile(r"^([A-Za-z0-9_.-]+):(?!=)", re.M)
ASSIGNED = re.compile(r"^(?:override\s+)?([A-Z][A-Z0-9_]*)\s*(:=|=|\+=)", re.M)
REFERENCED = re.compile(r"\$\((?:value |call qv,)?([A-Z][A-Z0-9_]*)\)")
# make's own and the environment's variables the Makefiles read without a user setting them
NOT_USER = {"MAKEFILE_LIST", "MAKEFLAGS", "CURDIR", "SHELL", "PATH", "HOME"}


def _targets() -> list[str]:
    names = set()
    for mk in MAKEFILES:
        names |= {t for t in TARGET.findall(mk.read_text()) if not t.startswith(".")}
    return sorted(names - {"clean"})  # clean runs rm -rf: not dry-run material


def user_variables() -> set[str]:
    """Variables the Makefiles read that a user may set: referenced, and assigned nowhere
    except as a default (``?=``)."""
    text = "\n".join(re.sub(r"(?m)^\s*#.*$", "", mk.read_text()) for mk in MAKEFILES)
    assigned = set(ASSIGNED.findall(text) and [m[0] for m in ASSIGNED.findall(text)])
    return {v for v in REFERENCED.findall(text)} - assigned - NOT_USER


def test_every_user_variable_is_declared_for_quoting() -> None:
    """USER_VARS (made raw text at parse time) lists every variable a user may set."""
    declared = re.search(r"^USER_VARS := ((?:.*\\\n)*.*)$", (ROOT / "Makefile").read_text(),
                         re.M)
    assert declared is not None
    names = set(declared.group(1).replace("\\\n", " ").split())
    assert user_variables() <= names, user_variables() - names
    assert {"SYSTEM", "FUZZ_CALLS", "SCENARIO", "CAMPAIGN", "OUT"} <= user_variables()


def _quoted_only(line: str, marker: str) -> bool:
    """Every occurrence of ``marker`` in the shell line is inside single quotes."""
    inside, i, spans = False, 0, []
    start = 0
    while i < len(line):
        if line[i] == "\\" and not inside:
            i += 2  # an escaped character outside quotes (the '\'' of an embedded quote)
            continue
        if line[i] == "'":
            if inside:
                spans.append((start, i))
            else:
                start = i
            inside = not inside
        i += 1
    for m in re.finditer(re.escape(marker), line):
        if not any(a < m.start() and m.end() <= b for a, b in spans):
            return False
    return True


PAYLOADS = ["x; touch {f}", "`touch {f}`", "$(touch {f})", "$(shell touch {f})",
            "x'; touch {f}; '", "${{HOME}}$(shell touch {f})"]


@pytest.mark.parametrize("where", ["command line", "environment"])
def test_no_payload_runs_or_escapes_its_quotes(tmp_path: Path, where: str) -> None:
    stamp = ROOT / ".venv" / ".installed-stamp"
    if not stamp.is_file():
        pytest.skip("the venv stamp is missing: make would print the venv setup only")
    variables = sorted(user_variables())
    targets = _targets()
    printed = 0
    for k, payload in enumerate(PAYLOADS):
        flag = tmp_path / f"PWNED{k}"
        text = payload.format(f=flag)
        for var in variables:
            env = {k2: v for k2, v in os.environ.items() if k2 not in ("MAKEFLAGS", "MFLAGS")}
            cmd = ["make", "-n", "-k", "-s", "--no-print-directory", "-C", str(ROOT), *targets]
            if where == "environment":
                env[var] = text
            else:
                cmd.append(f"{var}={text}")
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
            assert not flag.exists(), (var, text)  # nothing ran, not even at parse time
            for line in proc.stdout.splitlines():
                if str(flag) in line:
                    printed += 1
                    assert _quoted_only(line, str(flag)), (var, text, line)
    # the payloads did reach recipes (a test that saw none would prove nothing)
    assert printed >= len(PAYLOADS) * (len(variables) - 2), printed
