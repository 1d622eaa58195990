"""Every .npz a user hands the controllers is read one way: no pickle, bounded, clear errors."""

import numpy as np
import pytest

from handeye_controllers.gpr.pretraining import load_pretraining
from handeye_controllers.learning import storage
from handeye_controllers.learning.sizing import load_samples
from handeye_hal.errors import ConfigError

READERS = [lambda p: load_samples(p), lambda p: load_pretraining(p),
           lambda p: storage.read_npz(p, "test archive")]


@pytest.mark.parametrize("read", READERS)
def test_a_corrupt_archive_is_a_clear_error(tmp_path, read):
    path = tmp_path / "broken.npz"
    path.write_bytes(b"PK\x03\x04 this is not a zip archive")
    with pytest.raises(ConfigError, match=r"not a readable \.npz"):
        read(path)


@pytest.mark.parametrize("read", READERS)
def test_objects_are_refused_not_unpickled(tmp_path, read):
    path = tmp_path / "objects.npz"
    objects = np.array([{"a": 1}], dtype=object)
    np.savez(path, x=objects, y=np.zeros(1), a=objects, da=np.zeros(1), dz=np.zeros(1))
    with pytest.raises(ConfigError, match=r"readable|numbers"):
        read(path)


def test_an_archive_that_expands_too_far_is_refused_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "big.npz"
    np.savez_compressed(path, x=np.zeros((1000, 5)), y=np.zeros((1000, 3)))
    monkeypatch.setattr(storage, "MAX_BYTES", 10_000)
    with pytest.raises(ConfigError, match="expands to"):
        load_samples(path)


def test_a_good_archive_reads_as_floats(tmp_path):
    path = tmp_path / "samples.npz"
    np.savez(path, x=np.arange(10).reshape(5, 2), y=np.ones((5, 1), dtype=np.float32))
    x, y = load_samples(path)
    assert x.dtype == float and x.shape == (5, 2) and y.shape == (5, 1)
