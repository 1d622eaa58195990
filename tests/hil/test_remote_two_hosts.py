"""A served rig beyond one machine: the rig server in a network namespace of its own,
joined to the controller's by a veth pair (two hosts, 10.231.0.1 and 10.231.0.2, both in
namespaces this test makes, so nothing reaches any other network), lock-step, reproduces
the in-process run bit for bit."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from handeye_hal.recording import load_log

from ..conftest import REPO, SCENARIOS
from .namespace import namespace_available

pytestmark = pytest.mark.hil

pytest.importorskip("zmq", reason="the `remote` extra (pyzmq) is not installed")


@pytest.mark.skipif(not namespace_available(),
                    reason="two hosts are made as network namespaces joined by a veth pair "
                           "(unshare -n and ip, needs root)")
def test_a_rig_served_from_another_host_reproduces_the_in_process_run(tmp_path):
    scenario = SCENARIOS / "softarm-sine-pid.toml"
    python = sys.executable
    remote_plant = 'plant={name="remote", endpoint="tcp://10.231.0.2:5555", timeout=5.0}'
    script = tmp_path / "two-hosts.sh"
    script.write_text(textwrap.dedent(f"""\
        set -eu
        ip link set lo up
        # the rig's host: a namespace of its own, configured once its end of the pair is there
        unshare -n bash -c '
            for _ in $(seq 100); do ip link show vrig > /dev/null 2>&1 && break; sleep 0.1; done
            ip link set lo up
            ip addr add 10.231.0.2/30 dev vrig
            ip link set vrig up
            exec {python} -m handeye_hal.cli rig serve {scenario} \\
                --endpoint tcp://10.231.0.2:5555 --once' > {tmp_path}/server.out 2>&1 &
        server=$!
        sleep 0.2
        ip link add vctl type veth peer name vrig netns $server
        ip addr add 10.231.0.1/30 dev vctl
        ip link set vctl up
        for _ in $(seq 150); do grep -q serving {tmp_path}/server.out && break; sleep 0.1; done
        ip -o addr show vctl
        {python} -m handeye_hal.cli run {scenario} --set duration=4.0 --no-progress \\
            --out {tmp_path}/local > /dev/null
        {python} -m handeye_hal.cli run {scenario} --set duration=4.0 --no-progress \\
            --set '{remote_plant}' --out {tmp_path}/remote > /dev/null
        wait $server  # --once: it stops after the goodbye, and its end of the pair with it
        echo "server exit $?"
    """))
    result = subprocess.run(["unshare", "-n", "bash", str(script)], capture_output=True,
                            text=True, timeout=300, cwd=REPO, check=False)
    server = (tmp_path / "server.out").read_text() if (tmp_path / "server.out").exists() \
        else ""
    assert result.returncode == 0, result.stdout + result.stderr + server
    assert "server exit 0" in result.stdout, result.stdout + server
    assert "serving plant softarm on tcp://10.231.0.2:5555" in server
    assert "10.231.0.1/30" in result.stdout  # the controller's host, on its own address
    local, remote = load_log(tmp_path / "local"), load_log(tmp_path / "remote")
    assert local.rows == remote.rows > 0
    for name in local:
        np.testing.assert_array_equal(local[name], remote[name], err_msg=name)
