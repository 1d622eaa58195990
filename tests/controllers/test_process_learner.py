"""The learner in a process of its own (thesis 4.2.4): it learns, stops, and never pickles."""

import io
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from handeye_controllers.learning.frames import FrameError, read_frame, write_array, write_json
from handeye_controllers.learning.learner import InlineLearner, ProcessLearner
from handeye_controllers.learning.memory import FifoMemory, HypercubeBins, memory_from_spec
from handeye_controllers.learning.network import Network

from ..conftest import wait_until


def test_it_learns_as_the_inline_learner_does_and_stops():
    network = Network(1, 5, 1)
    weights = network.initial_weights(np.random.default_rng(0))
    xs = np.linspace(-1, 1, 60)[:, None]
    learner = ProcessLearner(network, FifoMemory(1, 1, 100), weights, evaluations_per_round=20)
    inline = InlineLearner(network, FifoMemory(1, 1, 100), weights, evaluations_per_round=20)
    try:
        for x in xs:
            learner.add(x, np.sin(2 * x))
            inline.add(x, np.sin(2 * x))
        for _ in range(30):
            inline.update()
            inline.memory.version += 1  # force another round, as time passes
        assert wait_until(lambda: learner.rounds >= 30)
        start = learner.fit_error(xs, np.sin(2 * xs))
        assert start < 0.5 * network.error(weights, xs, np.sin(2 * xs)) / len(xs)
        assert len(learner.memory) == 60  # the mirror here holds what the learner holds
    finally:
        learner.close()
    assert learner._process.returncode == 0
    learner.close()  # idempotent


def test_the_learner_process_ends_when_the_controller_process_dies(tmp_path):
    script = textwrap.dedent("""
        import os, numpy as np
        from handeye_controllers.learning.learner import ProcessLearner
        from handeye_controllers.learning.memory import FifoMemory
        from handeye_controllers.learning.network import Network
        net = Network(2, 4, 1)
        learner = ProcessLearner(net, FifoMemory(2, 1, 50), net.initial_weights(
            np.random.default_rng(0)))
        print(learner._process.pid, flush=True)
        os.kill(os.getpid(), 9)   # no close(): the controller crashes
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=False, timeout=60)
    child = int(result.stdout.split()[0])

    def gone():
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return True
        # a zombie (no parent left to reap it yet) counts as gone
        with open(f"/proc/{child}/stat") as stat:
            return stat.read().split()[2] == "Z"

    assert wait_until(gone, timeout=10.0)


def test_ctrl_c_reaches_the_controller_which_stops_its_learner():
    script = textwrap.dedent("""
        import signal, time, numpy as np
        # Ctrl-C as at a terminal, even when this test runs where SIGINT is ignored (a
        # background job): Python then installs no KeyboardInterrupt handler of its own
        signal.signal(signal.SIGINT, signal.default_int_handler)
        from handeye_controllers.learning.learner import ProcessLearner
        from handeye_controllers.learning.memory import FifoMemory
        from handeye_controllers.learning.network import Network
        net = Network(2, 4, 1)
        learner = ProcessLearner(net, FifoMemory(2, 1, 50), net.initial_weights(
            np.random.default_rng(0)))
        print(learner._process.pid, flush=True)
        try:
            time.sleep(60)
        except KeyboardInterrupt:
            learner.close()
            print("closed", learner._process.returncode, flush=True)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                              text=True, start_new_session=True)
    child = int(parent.stdout.readline())
    time.sleep(1.0)  # the learner is up
    os.killpg(parent.pid, signal.SIGINT)  # Ctrl-C at a terminal signals the whole group
    out, _ = parent.communicate(timeout=30)
    assert out.strip() == "closed 0"  # the learner stopped in order, not by the signal
    assert not os.path.exists(f"/proc/{child}")


def test_frames_round_trip_and_refuse_anything_else():
    stream = io.BytesIO()
    write_json(stream, {"a": 1})
    write_array(stream, b"S", np.array([1.0, 2.5]))
    stream.seek(0)
    assert read_frame(stream) == ("C", {"a": 1})
    kind, data = read_frame(stream)
    assert kind == "S" and data.tolist() == [1.0, 2.5]
    assert read_frame(stream) is None
    for bad in (b"\x00\x00\x00\x00X", b"\x05\x00\x00\x00Sabcde", b"\xff\xff\xff\x7fS"):
        with pytest.raises(FrameError):
            read_frame(io.BytesIO(bad))


def test_memories_round_trip_through_their_spec():
    for memory in (FifoMemory(3, 2, 7), HypercubeBins([0, 0], [1, 2], [3, 4], 1,
                                                      replace="newer", max_age=9)):
        again = memory_from_spec(memory.spec())
        assert type(again) is type(memory) and again.spec() == memory.spec()


def test_a_controller_runs_with_its_learners_in_processes(tmp_path):
    from handeye_hal.runner import run_scenario
    from handeye_hal.scenario import load_scenario

    from ..conftest import SCENARIOS

    scenario = load_scenario(SCENARIOS / "softarm-sine-network.toml",
                             ["duration=4.0", 'controller.learning="process"'])
    result = run_scenario(scenario, tmp_path / "run", progress=False)
    assert result.status == "completed"
    assert (tmp_path / "run" / "learned" / "state.npz").is_file()
    mine = []  # learner processes still running as our children
    for pid in subprocess.run(["pgrep", "-f", "handeye_controllers.learning.lummel"],
                              capture_output=True, text=True, check=False).stdout.split():
        try:
            with open(f"/proc/{pid}/stat") as stat:
                fields = stat.read().split()
        except FileNotFoundError:
            continue
        if fields[3] == str(os.getpid()) and fields[2] != "Z":
            mine.append(pid)
    assert not mine


def test_weights_set_on_the_controllers_side_reach_the_learner_process():
    """A loaded state's weights: the process trains on from them (it went on from its own
    initial weights, and its next round replaced the loaded ones)."""
    network = Network(1, 5, 1)
    start = network.initial_weights(np.random.default_rng(0))
    loaded = start + 3.0
    learner = ProcessLearner(network, FifoMemory(1, 1, 100), start, evaluations_per_round=1)
    try:
        learner.set_weights(loaded)
        for x in np.linspace(-1, 1, 30):
            learner.add(np.array([x]), np.array([np.sin(2 * x)]))
        assert wait_until(lambda: learner.rounds >= 3)
        trained = learner.weights()
        assert np.linalg.norm(trained - loaded) < 0.2 * np.linalg.norm(trained - start)
    finally:
        learner.close()
    assert learner._process.returncode == 0
