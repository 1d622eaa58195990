"""An arm from its DH table: OSCAR-6's table as a file gives the built-in OSCAR plant's
forward kinematics to 1e-12 m; bad tables are refused naming what is wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest

from handeye_hal.errors import ConfigError
from handeye_plants.arm import TABLES, load_dh, parse_dh
from handeye_plants.oscar.kinematics import forward_kinematics


def test_oscar6_from_its_table_file_is_the_built_in_oscar_to_a_picometre():
    arm = load_dh(TABLES / "oscar6.toml")
    assert arm.name == "OSCAR-6" and arm.n_joints == 6
    rng = np.random.default_rng(0)
    for q in rng.uniform(-math.pi, math.pi, (200, 6)):
        np.testing.assert_allclose(arm.forward(q), forward_kinematics(q), rtol=0, atol=1e-12)
    frames = arm.link_frames(np.zeros(6))
    assert len(frames) == 6
    np.testing.assert_allclose(frames[0][:3, 3], [0, 0, 0.46], atol=1e-15)  # the shoulder


def test_a_prismatic_joint_moves_along_its_z_and_units_convert():
    arm = parse_dh({"columns": ["b_mm", "e", "alpha", "theta_deg"],
                    "joints": ["prismatic", "revolute"],
                    "table": [[100, 0.0, 0.0, 0], [0, 0.5, 0.0, 90]],
                    "lower": [0.0, -3.0], "upper": [1.0, 3.0]})
    np.testing.assert_allclose(arm.table[0], [0, 0, 0, 0.1])  # θ, α, e, b in SI
    at = arm.forward([0.2, 0.0])
    np.testing.assert_allclose(at[:3, 3], [0.0, 0.5, 0.3], atol=1e-15)  # 0.1 + 0.2 up


@pytest.mark.parametrize("change, message", [
    ({"columns": ["theta", "alpha", "e"]}, "must name the four columns"),
    ({"columns": ["theta", "alpha", "e", "speed"]}, "column 'speed'"),
    ({"columns": ["theta_deg", "alpha", "e_deg", "b"]}, "'e_deg' is in rad, but 'e' is in m"),
    ({"joints": ["revolute"]}, "'revolute' or 'prismatic' for each of the 2 rows"),
    ({"table": [[0, 0, 0], [0, 0, 0, 0]]}, "rows of four numbers"),
    ({"table": [[0, 0, 0, "x"], [0, 0, 0, 0]]}, "not a number"),
    ({"table": [[0, 0, 0, float("nan")], [0, 0, 0, 0]]}, "not finite"),
    ({"lower": [1.0, 0.0], "upper": [0.0, 1.0]}, "lower end must be below"),
    ({"reach": 2}, "unknown key 'reach'"),
])
def test_a_bad_table_is_refused_naming_what_is_wrong(change, message):
    raw = {"columns": ["theta", "alpha", "e", "b"], "joints": ["revolute", "revolute"],
           "table": [[0, 0, 0.5, 0], [0, 0, 0.5, 0]], **change}
    with pytest.raises(ConfigError, match=message):
        parse_dh(raw, "test table")


def test_a_missing_or_malformed_file_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="cannot read the DH table"):
        load_dh(tmp_path / "none.toml")
    (tmp_path / "bad.toml").write_text("columns = [")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_dh(tmp_path / "bad.toml")
