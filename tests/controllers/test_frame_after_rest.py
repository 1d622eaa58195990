"""FrameAfterRest: only frames exposed after the arm stopped, each once."""

import numpy as np

from handeye_controllers.camera_input import FrameAfterRest
from handeye_hal.types import Frame, JointState

IMAGE = np.zeros((4, 4), dtype=np.uint8)


def joints(t, moving):
    return JointState(t=t, q=np.zeros(2), dq=np.full(2, 0.3 if moving else 0.0))


def frame(t, sequence):
    return Frame(t=t, image=IMAGE, sequence=sequence)


def test_a_frame_exposed_during_the_move_is_not_taken():
    frames = FrameAfterRest()
    assert frames.take(joints(0.0, False), frame(0.0, 0))  # at rest from the start
    frames.expect_motion()
    assert not frames.take(joints(0.04, True), frame(0.04, 1))
    # at rest from 0.12 s, but the newest frame was exposed at 0.08 s, on the way
    assert not frames.take(joints(0.12, False), frame(0.08, 2))
    assert frames.take(joints(0.16, False), frame(0.16, 4))
    assert not frames.take(joints(0.20, False), frame(0.16, 4))  # each frame once


def test_a_move_sent_but_not_yet_started_still_waits():
    frames = FrameAfterRest()
    frames.expect_motion()
    # the arm has not moved yet: the rest counts from now, not from before the command
    assert not frames.take(joints(0.04, False), frame(0.0, 0))
    assert frames.take(joints(0.08, False), frame(0.08, 1))
