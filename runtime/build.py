"""Compile the runtime (``csrc/elsnet.c``) with a generated library into a cached shared object.

The cache key is the SHA-256 of every source, the compiler and the flags, so editing or
regenerating ``generated/<system>/`` rebuilds automatically. Binaries go under ``build/runtime/``
in the repository when it is writable, else under the user's temp folder; never committed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import subprocess
import tempfile
from pathlib import Path

from elsync.derive import precision as precision_of
from elsync.derive.codegen import toolchain
from elsync.derive.errors import PrecisionError
from elsync.derive.resources import derive_hint

from .errors import BuildError

ROOT = Path(__file__).resolve().parents[1]
# A checkout has its pyproject.toml beside the packages; an installed copy (site-packages) does not.
IN_CHECKOUT = (ROOT / "pyproject.toml").is_file()
CSRC = Path(__file__).resolve().parent / "csrc"
STRICT = list(toolchain.STRICT)
# No -ffast-math and no FMA contraction (toolchain.FP): results are the same bits on every host
# for libm-free kernels (docs/runtime.md, "Reproducibility"); -march=native changes instructions,
# not results.
DEFAULT_OPT = " ".join(["-O3", "-march=native", *toolchain.FP])
OPT = os.environ.get("ELSYNC_RUNTIME_CFLAGS", DEFAULT_OPT).split() + ["-fPIC"]


def generated_dir(system: str, root: Path | None = None) -> Path:
    """``generated/<system>`` of ``root``: by default the checkout's, or, for an installed copy,
    the current folder's (where ``elsync derive`` writes by default)."""
    base = root or (ROOT if IN_CHECKOUT else Path.cwd())
    return base / "generated" / system


def private(folder: Path) -> str | None:
    """Why ``folder`` may not hold compiled code this process loads (None: it may): it must be
    a real folder (no symbolic link), owned by this user and writable by nobody else."""
    try:
        st = folder.lstat()
    except OSError as exc:
        return f"cannot be inspected: {exc.strerror or exc}"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder (or is a symbolic link)"
    if st.st_uid != os.geteuid():
        return f"is owned by uid {st.st_uid}, not by this user ({os.geteuid()})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"is writable by other users (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def _private_dir(folder: Path) -> Path:
    """``folder`` created 0700 when missing, then checked with :func:`private`."""
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    why = private(folder)
    if why is not None:
        raise BuildError("runtime", f"build cache {folder} {why}: refusing to build or load "
                         "code there (set ELSYNC_RUNTIME_CACHE to a private folder)")
    return folder


def cache_root() -> Path:
    """The private cache folder of compiled runtimes: ``$ELSYNC_RUNTIME_CACHE``,
    ``<checkout>/build/runtime`` (or, for an installed copy, ``$XDG_CACHE_HOME/elsync/runtime``)
    or, when that cannot be created, ``$TMPDIR/elsync-runtime-<uid>``. Whichever is used must
    be owned by this user and writable by nobody else (:func:`private`, created 0700), or
    BuildError: code is never built in, nor loaded from, a folder another user could write."""
    env = os.environ.get("ELSYNC_RUNTIME_CACHE")
    if env:
        return _private_dir(Path(env))
    xdg = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    cand = ROOT / "build" / "runtime" if IN_CHECKOUT else xdg / "elsync" / "runtime"
    try:
        cand.mkdir(parents=True, exist_ok=True, mode=0o700)
        if os.access(cand, os.W_OK):
            return _private_dir(cand)
    except OSError:
        pass
    return _private_dir(Path(tempfile.gettempdir()) / f"elsync-runtime-{os.geteuid()}")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _verified(lib: Path) -> bool:
    """The cached library is the one built there: its SHA-256 equals the one recorded when it
    was built (``<lib>.sha256``) and its folder is private."""
    record = lib.with_name(lib.name + ".sha256")
    try:
        return private(lib.parent) is None and record.read_text().strip() == _digest(lib)
    except OSError:
        return False


def _remove_stale_builds(out_dir: Path) -> None:
    """Compile folders of killed builds (``.build-<pid>-*`` whose process is gone)."""
    for d in out_dir.glob(".build-*"):
        pid = d.name.split("-")[1]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            shutil.rmtree(d, ignore_errors=True)


# Runtime sources #included by elsnet.c (one translation unit), not compiled on their own.
INCLUDED = ("integrators.c", "config.def", "portable_math.h")


def _inputs(system: str, gen: Path) -> list[Path]:
    """Every file the library is built from: the C sources, then the headers and the files
    elsnet.c includes."""
    return [gen / f"{system}.c", gen / f"{system}_kernels.c", CSRC / "elsnet.c",
            CSRC / "scan.c", gen / f"{system}.h", gen / f"{system}_kernels.h",
            *(CSRC / name for name in INCLUDED)]


def require_build(system: str, gen: Path, build: str, what: str) -> None:
    """Refuse ``build`` (double or float) of a library generated without it (its layout.json
    ``precisions``; a folder without a readable layout.json is left to the missing-file
    checks)."""
    import json

    try:
        doc = json.loads((gen / "layout.json").read_text())
    except (OSError, ValueError):
        return
    if not isinstance(doc, dict):
        return
    try:
        precision_of.require(doc, build, system, what)
    except PrecisionError as err:
        raise BuildError(system, str(err)) from None


def _sources(system: str, gen: Path) -> list[Path]:
    require_build(system, gen, "double", "the simulation runtime")
    files = [f for f in _inputs(system, gen) if f.suffix == ".c" and f.name not in INCLUDED]
    missing = [str(f) for f in files + [gen / f"{system}.h"] if not f.is_file()]
    if missing:
        raise BuildError(system, "missing " + ", ".join(missing) +
                         f" (run {derive_hint(system)})")
    return files


def defines(system: str) -> list[str]:
    """Preprocessor flags that select the system prefix in ``elsnet.c``. ``elsnet.c`` #includes
    the generated wrapper source (one translation unit) with ``-D<SYSTEM>_INTERNAL_UNCHECKED``,
    which compiles the wrapper's static (never exported) unchecked fused entry points."""
    out = [f"-DELS_SYS={system}", f"-DELS_SYS_UP={system.upper()}",
           f'-DELS_HEADER="{system}.h"', f'-DELS_SOURCE="{system}.c"',
           f"-D{system.upper()}_INTERNAL_UNCHECKED"]
    return out


_MEMO: dict[tuple, Path] = {}


def _stat(f: Path) -> tuple:
    st = f.stat()
    return (str(f), st.st_ino, st.st_mtime_ns, st.st_size)


def _signature(system: str, gen: Path, cc: str) -> tuple | None:
    """Memo key: compiler, cache override and the stat of every source (None: one is missing,
    the slow path reports it)."""
    try:
        return (cc, os.environ.get("ELSYNC_RUNTIME_CACHE"),
                *(_stat(f) for f in _inputs(system, gen)))
    except OSError:
        return None


def library_path(system: str, gen: Path | None = None, cc: str | None = None) -> Path:
    """Path of the compiled runtime for ``system``; compiles it when absent or stale."""
    gen = gen or generated_dir(system)
    cc = cc or os.environ.get("CC", "cc")
    # Sources unchanged since the last call (same inode, mtime and size, taken before reading):
    # the same library, without reading and hashing them again (a campaign asks several times
    # per run, so this path does nothing but the stats).
    sig = _signature(system, gen, cc)
    known = _MEMO.get(sig) if sig is not None else None
    if known is not None and known.is_file():
        return known
    srcs = _sources(system, gen)
    if shutil.which(cc) is None:
        raise BuildError(system, f"C compiler {cc!r} not found")
    files = _inputs(system, gen)
    sig = sig or _signature(system, gen, cc)
    # Snapshot every source once: the hash and the compile see the same bytes even if
    # generated/<system>/ is being rewritten meanwhile.
    blobs = {f.name: f.read_bytes() for f in files}
    h = hashlib.sha256()
    for name, data in blobs.items():
        h.update(name.encode() + b"\0" + data)
    h.update(" ".join([cc, *STRICT, *OPT, *defines(system)]).encode())
    out_dir = cache_root() / f"{system}-{h.hexdigest()[:16]}"
    lib = out_dir / f"libelsnet_{system}.so"
    if lib.is_file() and _verified(lib):
        if sig is not None:
            _MEMO[sig] = lib
        return lib
    names = [src.name for src in srcs if src.name != f"{system}.c"]  # .c #included by elsnet.c
    _build_shared(system, lib, blobs, names, [*STRICT, *OPT, *defines(system)], cc)
    if sig is not None:
        _MEMO[sig] = lib
    return lib


def _build_shared(system: str, lib: Path, blobs: dict[str, bytes], names: list[str],
                  flags: list[str], cc: str) -> None:
    """Compile ``names`` (of the snapshotted ``blobs``) with ``flags`` into the shared object
    ``lib`` in its private cache folder: a temp build folder, then the library and its SHA-256
    sidecar renamed into place (a killed build leaves nothing half-written)."""
    out_dir = lib.parent
    _private_dir(out_dir)
    _remove_stale_builds(out_dir)
    wd = Path(tempfile.mkdtemp(prefix=f".build-{os.getpid()}-", dir=out_dir))
    try:
        for name, data in blobs.items():
            (wd / name).write_bytes(data)
        objs = []
        for name in names:
            obj = wd / f"{Path(name).stem}.o"
            extra = ["-Wno-unused-parameter"] if "_kernels" in name else []
            _run(system, [cc, *flags, *extra, f"-I{wd}", "-c", str(wd / name), "-o", str(obj)])
            objs.append(obj)
        tmp = wd / lib.name
        _run(system, [cc, "-shared", *map(str, objs), "-lm", "-o", str(tmp)])
        record = wd / (lib.name + ".sha256")
        record.write_text(_digest(tmp) + "\n")
        os.replace(tmp, lib)
        os.replace(record, lib.with_name(lib.name + ".sha256"))
    finally:
        shutil.rmtree(wd, ignore_errors=True)


def _run(system: str, cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BuildError(system, " ".join(cmd) + "\n" + proc.stderr.strip())


def bench_executable(system: str, gen: Path | None = None, cc: str | None = None) -> Path:
    """``csrc/bench_main.c`` linked against the cached runtime library (benchmarks only)."""
    lib = library_path(system, gen, cc)
    tag = hashlib.sha256((CSRC / "bench_main.c").read_bytes() +
                         (CSRC / "config.def").read_bytes()).hexdigest()[:8]
    exe = lib.parent / f"bench_main_{system}_{tag}"
    if not exe.is_file():
        cc = cc or os.environ.get("CC", "cc")
        tmp = lib.parent / f".tmp-{os.getpid()}-{exe.name}"
        _run(system, [cc, *STRICT, *OPT, str(CSRC / "bench_main.c"), str(lib),
                      f"-Wl,-rpath,{lib.parent}", "-lm", "-o", str(tmp)])
        os.replace(tmp, exe)
    return exe


# ------------------------------------------------------------------------------ flight loop

FLIGHT_PRECISIONS = precision_of.BUILDS


def flight_defines(system: str, precision: str, executive: bool = False) -> list[str]:
    """Flags of ``csrc/flight_ctl.c`` and the library it drives, in ``precision``; the same
    (with the board's CPU flags) as the target build of processor-in-the-loop. ``executive``:
    every agent through the generated bare-metal executive (``elsync fsw --target baremetal``)."""
    out = [f"-DELS_SYS={system}", f"-DELS_SYS_UP={system.upper()}", f'-DELS_HEADER="{system}.h"']
    if executive:
        out += ["-DFLIGHT_EXEC", f'-DELS_EXEC_HEADER="{system}_exec.h"']
    if precision == "float":
        out += [*precision_of.defines(system, precision), "-DFLIGHT_REAL_FLOAT"]
    return out


def flight_sources(system: str, gen: Path, precision: str) -> list[Path]:
    """The C sources of the flight controller: the wrapper, the kernels of ``precision``, and
    ``csrc/flight_ctl.c``."""
    kern = gen / precision_of.kernels_file(system, precision)
    return [gen / f"{system}.c", kern, CSRC / "flight_ctl.c"]


def executive_files(gen: Path) -> dict[str, bytes]:
    """The generated bare-metal executive and core of the library in ``gen`` (name -> bytes)."""
    from elsync.derive.fsw import generate

    return {k: v.encode() for k, v in generate(gen, "baremetal").items()}


def flight_library(system: str, precision: str, gen: Path | None = None,
                   cc: str | None = None, executive: bool = False) -> Path:
    """Shared object of the flight controller (SIL): ``csrc/flight_ctl.c`` with the generated
    library in ``precision`` (and, with ``executive``, the generated bare-metal executive),
    cached like the runtime (private folder, SHA-256 sidecar)."""
    if precision not in FLIGHT_PRECISIONS:
        raise BuildError(system, f"precision {precision!r}: expected one of {FLIGHT_PRECISIONS}")
    gen = gen or generated_dir(system)
    cc = cc or os.environ.get("CC", "cc")
    require_build(system, gen, precision, "the flight loop in " + precision)
    srcs = flight_sources(system, gen, precision)
    headers = [gen / f"{system}.h", gen / f"{system}_kernels.h", CSRC / "flight_ctl.h"]
    missing = [str(f) for f in srcs + headers if not f.is_file()]
    if missing:
        raise BuildError(system, "missing " + ", ".join(missing) +
                         f" (run {derive_hint(system)})")
    if shutil.which(cc) is None:
        raise BuildError(system, f"C compiler {cc!r} not found")
    blobs = {f.name: f.read_bytes() for f in srcs + headers}
    names = [f.name for f in srcs]
    if executive:
        blobs.update(executive_files(gen))
        names += [f"{system}_fsw.c", f"{system}_exec.c"]
    flags = [*STRICT, *OPT, *flight_defines(system, precision, executive)]
    h = hashlib.sha256(" ".join([cc, *flags]).encode())
    for name, data in blobs.items():
        h.update(name.encode() + b"\0" + data)
    kind = "exec" if executive else "flight"
    out_dir = cache_root() / f"{system}-{kind}-{precision}-{h.hexdigest()[:16]}"
    lib = out_dir / f"libflight_{system}_{precision}.so"
    if lib.is_file() and _verified(lib):
        return lib
    _build_shared(system, lib, blobs, names, flags, cc)
    return lib
