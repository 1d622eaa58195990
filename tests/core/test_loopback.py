"""Every server the project starts or documents binds loopback: the embedded Dask cluster
of a sweep and the external-cluster commands of docs/sweeps.md, as written there."""

import os
import re
import shlex
import socket
import subprocess
import time

import psutil

from ..conftest import REPO

LOOPBACK = ("127.0.0.1", "::1")


def listening(pids):
    """(ip, port) of every listening TCP socket of the processes ``pids``."""
    found = []
    for connection in psutil.net_connections(kind="inet"):
        if connection.status == psutil.CONN_LISTEN and connection.pid in pids:
            found.append((connection.laddr.ip, connection.laddr.port))
    return found


def tree(pid):
    process = psutil.Process(pid)
    return {pid, *(child.pid for child in process.children(recursive=True))}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_embedded_cluster_of_a_sweep_listens_on_loopback_only():
    from handeye_hal.sweep.engine import sweep_client

    with sweep_client(workers=2) as client:
        client.run(os.getpid)  # the workers are up
        sockets = listening(tree(os.getpid()))
    assert len(sockets) >= 4  # scheduler, its HTTP server, two workers (and nannies)
    assert all(ip in LOOPBACK for ip, _ in sockets), sockets


def test_the_documented_external_cluster_listens_on_loopback_only():
    text = (REPO / "docs" / "sweeps.md").read_text()
    block = text[text.index("<!-- loopback-cluster -->"):]
    block = block[block.index("```sh\n") + 6:]
    block = block[:block.index("```")]
    scheduler, worker = (line.rstrip(" &") for line in block.splitlines()
                         if line.startswith("dask "))
    port, http = free_port(), free_port()
    scheduler = scheduler.replace("8786", str(port)).replace("8787", str(http))
    worker = worker.replace("8786", str(port))
    started = [subprocess.Popen(shlex.split(scheduler), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        time.sleep(2.0)
        started.append(subprocess.Popen(shlex.split(worker), stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL, start_new_session=True))
        from distributed import Client

        with Client(f"tcp://127.0.0.1:{port}", timeout="20s") as client:
            client.wait_for_workers(2, timeout=30)
            pids = set().union(*(tree(p.pid) for p in started))
            sockets = listening(pids)
    finally:
        for process in started:
            os.killpg(process.pid, 15)
        for process in started:
            process.wait(timeout=20)
    assert len(sockets) >= 6, sockets
    assert all(ip in LOOPBACK for ip, _ in sockets), sockets
    assert re.search(r"--dashboard-address 127\.0\.0\.1", scheduler)
