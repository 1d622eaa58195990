"""Running servo-valve units and a host across processes on udp_multicast, only inside a
private network namespace (``unshare -n``): outside one its multicast groups would leave
the machine."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

from ..conftest import REPO

SKIP_REASON = ("udp_multicast across processes runs only inside a private network namespace "
               "(unshare -n, needs root): its multicast groups would otherwise leave the "
               "machine")


def namespace_available() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    probe = subprocess.run(["unshare", "-n", "true"], capture_output=True, check=False)
    return probe.returncode == 0


def serve_and_run(tmp_path: Path, serve: str, host: str) -> tuple[str, str]:
    """In a fresh namespace (loopback up, multicast routed to it): ``handeye valve serve
    <serve>`` in the background, then the shell command ``host``, then SIGTERM to the
    server. Asserts that both ended cleanly; returns the script's and the server's output."""
    script = tmp_path / "hil.sh"
    script.write_text(textwrap.dedent(f"""\
        set -eu
        ip link set lo up
        ip route add 224.0.0.0/4 dev lo
        {sys.executable} -m handeye_hal.cli valve serve {serve} > {tmp_path}/server.out 2>&1 &
        server=$!
        for _ in $(seq 100); do grep -q serving {tmp_path}/server.out && break; sleep 0.1; done
        {host}
        kill -TERM $server
        wait $server
        echo "server exit $?"
    """))
    result = subprocess.run(["unshare", "-n", "bash", str(script)], capture_output=True,
                            text=True, timeout=300, cwd=REPO, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "server exit 0" in result.stdout
    return result.stdout, (tmp_path / "server.out").read_text()
