"""The Gymnasium adapter: registered ids, seeding, vector envs, and policies as controllers."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import handeye_hal.gym.envs as envs
from handeye_hal.errors import ConfigError
from handeye_hal.gym.env import HandeyeEnv
from handeye_hal.runner import run_scenario
from handeye_hal.scenario import load_scenario

from ..conftest import SCENARIOS


@pytest.mark.filterwarnings("ignore::UserWarning")  # SI-unit boxes, not normalised ones
@pytest.mark.parametrize("env_id", sorted(envs.SCENARIOS))
def test_every_registered_environment_passes_check_env(env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        observation, _ = env.reset(seed=3)
        assert all(np.all(np.isfinite(v)) for v in observation.values())
    finally:
        env.close()


def same(a, b):
    return all(np.array_equal(x[k], y[k]) for x, y in zip(a, b, strict=True) for k in x)


@pytest.mark.parametrize("env_id", sorted(envs.SCENARIOS))
def test_the_seed_decides_the_episode(env_id):
    env = gym.make(env_id)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(5)]
    env.close()

    def run(seed):
        env = gym.make(env_id)
        try:
            observation, _ = env.reset(seed=seed)
            seen = [observation]
            for action in actions:
                seen.append(env.step(action)[0])
            return seen
        finally:
            env.close()

    assert same(run(7), run(7))
    assert not same(run(7), run(8))


@pytest.mark.filterwarnings("ignore::UserWarning")  # SB3's advice on unnormalised boxes
@pytest.mark.parametrize("env_id", sorted(envs.SCENARIOS))
def test_stable_baselines3_checks_and_trains_on_every_environment(env_id, tmp_path,
                                                                  monkeypatch):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # SB3's logger makes a folder per learn
    env = gym.make(env_id)
    try:
        sb3_check_env(env.unwrapped, warn=True)
        model = PPO("MultiInputPolicy", env, n_steps=16, batch_size=8, n_epochs=1, seed=1,
                    device="cpu")
        model.learn(total_timesteps=16)
        action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
        assert env.action_space.contains(action.astype(np.float32))
    finally:
        env.close()


def test_observation_keys_hold_no_dot_and_scalars_are_arrays():
    env = gym.make("handeye/OscarReach-v0")
    try:
        observation, _ = env.reset(seed=1)
        assert not [k for k in observation if "." in k]
        assert all(isinstance(v, np.ndarray) and v.ndim >= 1 for v in observation.values())
        assert observation["features/object/area"].shape == (1,)
        assert env.observation_space["reference/goal_area"].shape == (1,)
    finally:
        env.close()


def test_an_environment_pickles_by_its_arguments():
    import pickle

    env = gym.make("handeye/SoftArm-v0", overrides=["duration=1.0"])
    try:
        copy = pickle.loads(pickle.dumps(env.unwrapped))
        try:
            assert copy.observation_space == env.observation_space
            first, _ = env.reset(seed=4)
            again, _ = copy.reset(seed=4)
            assert same([first], [again])
            assert copy.scenario.duration == 1.0
        finally:
            copy.close()
    finally:
        env.close()


def test_the_examples_of_docs_gymnasium_run(tmp_path):
    import os
    import subprocess
    import sys

    from ..conftest import REPO

    text = (REPO / "docs" / "gymnasium.md").read_text()
    blocks = [part.split("```", 1)[0] for part in text.split("```python\n")[1:]]
    assert len(blocks) >= 3
    for code in blocks:
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=False, timeout=600, cwd=REPO,
                                env=dict(os.environ, SB3_LOGDIR=str(tmp_path)))
        assert result.returncode == 0, code + result.stderr[-2000:]


def test_four_copies_run_as_a_vector_env():
    vector = gym.vector.SyncVectorEnv([lambda: gym.make("handeye/SoftArm-v0")] * 4)
    try:
        observations, _ = vector.reset(seed=[1, 2, 3, 4])
        assert observations["q"].shape == (4, 1)
        for _ in range(10):
            observations, rewards, *_ = vector.step(vector.action_space.sample())
        assert rewards.shape == (4,) and np.all(rewards <= 0)
    finally:
        vector.close()


def test_overrides_change_the_scenario_and_actions_are_checked():
    env = gym.make("handeye/SoftArm-v0", overrides=["plant.joints=3", "duration=0.1"])
    try:
        assert env.action_space.shape == (6,)  # two tubes per joint
        env.reset(seed=1)
        steps = 0
        truncated = False
        while not truncated:
            *_, truncated, _ = env.step(env.action_space.sample())
            steps += 1
        assert steps == 5  # 0.1 s of 20 ms ticks
        with pytest.raises(ConfigError, match="expected a finite action of shape"):
            env.unwrapped.actions.command(np.zeros(3))
    finally:
        env.close()


def test_any_scenario_file_is_an_environment():
    env = HandeyeEnv(SCENARIOS / "quickstart.toml", frames=False)
    try:
        observation, _ = env.reset(seed=0)
        assert set(observation) >= {"q", "dq", "reference/q"}
        assert env.step(env.action_space.sample())[1] <= 0.0
    finally:
        env.close()


def test_a_scripted_policy_drives_the_softarm_as_well_as_the_pid(tmp_path):
    pid = run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml",
                                     ["recording.plots=false"]), tmp_path / "pid", progress=False)
    policy = run_scenario(load_scenario(SCENARIOS / "softarm-sine-pid.toml", [
        "recording.plots=false",
        'controller={ name = "policy", policy = "handeye_hal.gym.policies:JointPIDPolicy" }']),
        tmp_path / "policy", progress=False)
    assert policy.status == "completed"
    assert policy.metrics["rms_error_deg"] <= pid.metrics["rms_error_deg"] + 0.5

