"""≥ 10⁵ random frames (and, on udp_multicast, ≥ 10³ garbage datagrams) at a running unit:
afterwards SDO, heartbeat and a lock-step run reproducing the in-process run still work."""

import json
import subprocess
import sys

import pytest

from ..conftest import REPO
from .namespace import namespace_available

pytestmark = [pytest.mark.hil, pytest.mark.slow]

sys.path.insert(0, str(REPO / "benchmarks"))
from can_fuzz import fuzz  # noqa: E402 - the benchmark's own fuzzer


def test_the_unit_survives_random_frames_on_the_virtual_bus():
    out = fuzz("virtual", "fuzz-test", 100_000, 0, seed=7)
    assert all(out["checks"].values()), out
    assert out["malformed"] > 50 and out["unexpected"] > 50_000  # counted, not raised


@pytest.mark.skipif(not namespace_available(),
                    reason="udp_multicast runs only inside a private network namespace "
                           "(unshare -n, needs root): its groups would leave the machine")
def test_the_unit_survives_frames_and_datagrams_on_udp_multicast():
    result = subprocess.run([sys.executable, str(REPO / "benchmarks" / "can_fuzz.py"),
                             "--json", "--frames", "100000", "--garbage", "1000"],
                            capture_output=True, text=True, check=False, timeout=900)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["frames"] == 100_000 and out["undecodable"] == 1000
    assert all(out["checks"].values()), out
