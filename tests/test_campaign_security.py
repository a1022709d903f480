"""The local Dask cluster accepts only this process (issue 21): mutual TLS with keys made for
the cluster alone. A process of another user (uid 65534, when the tests may switch to it) and a
process of this user without the keys both fail the handshake with the scheduler and with every
worker; this process's own client runs work."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from urllib.parse import urlsplit

import pytest
from distributed import Client

from elsync.runtime.campaign.execute import local_cluster

# A stranger's probe: only the standard library (it runs as a user who cannot read the venv).
PROBE = r"""
import socket, ssl, sys
host, port = sys.argv[1], int(sys.argv[2])
ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
try:
    with socket.create_connection((host, port), timeout=10) as raw:
        with ctx.wrap_socket(raw) as s:
            s.sendall(b"\x00" * 64)
            print("ACCEPTED" if s.recv(1) else "CLOSED")
except (ssl.SSLError, OSError) as exc:
    print("REFUSED", type(exc).__name__)
"""


def _probe(address: str, user: int | None) -> str:
    u = urlsplit(address)
    python = shutil.which("python3", path="/usr/bin") or sys.executable
    kwargs = {"user": user, "group": user} if user is not None else {}
    out = subprocess.run([python, "-c", PROBE, u.hostname or "", str(u.port)],
                         capture_output=True, text=True, timeout=60, **kwargs)
    return out.stdout.strip() or out.stderr.strip()


@pytest.fixture(scope="module")
def cluster():
    c = local_cluster(1)
    yield c
    c.close()


def test_the_cluster_speaks_mutual_tls_on_loopback(cluster) -> None:
    with Client(cluster) as client:
        assert client.submit(pow, 2, 10).result() == 1024
        addresses = [cluster.scheduler_address, *client.scheduler_info()["workers"]]
    assert all(a.startswith("tls://127.0.0.1:") for a in addresses), addresses


@pytest.mark.parametrize("who", ["this user without the keys", "another user (uid 65534)"])
def test_a_process_without_the_keys_is_refused(cluster, who: str) -> None:
    user = None
    if "another" in who:
        if os.geteuid() != 0:
            pytest.skip("switching to uid 65534 needs root")
        user = 65534
    with Client(cluster) as client:
        addresses = [cluster.scheduler_address, *client.scheduler_info()["workers"]]
    for address in addresses:
        got = _probe(address, user)
        assert got.startswith(("REFUSED", "CLOSED")), (address, got)
    # and Dask itself, plain TCP, from this user: the scheduler closes the connection
    with pytest.raises(OSError):
        Client(cluster.scheduler_address.replace("tls://", "tcp://"), timeout=5)
