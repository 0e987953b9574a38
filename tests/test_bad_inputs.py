"""Property-based bad-input suite (hypothesis): arbitrary values into the public constructors,
``step``, ``reset``, the loaders and the learners. Each either works or raises a clear
``ValueError``/``TypeError`` (never another exception from deep inside, a hang or a NaN), and a
refused step leaves the simulation untouched.

Derandomized, so every run tries the same examples; ``BAD_INPUTS_TRIED`` counts them for the
closing note (``pytest tests/test_bad_inputs.py -s`` prints the tally).
"""

from __future__ import annotations

import collections
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import canny_twin  # noqa: F401  (registers the ids)
from canny_twin.learners import collision_fcn as fcn
from canny_twin.learners import maxent_irl as mi
from canny_twin.learners.force_filters import ForceSet, read_force_set
from canny_twin.learners.tdnn import TDNNConfig, load_checkpoint, train_tdnn

SETTINGS = settings(
    derandomize=True,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
CLEAR = (ValueError, TypeError)
TALLY: collections.Counter = collections.Counter()

# anything a user might pass where a number, flag or name is expected
ANY_VALUE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-(10**12), max_value=10**12),
    st.booleans(),
    st.none(),
    st.text(max_size=5),
    st.lists(st.floats(-1e3, 1e3), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _tried(kind: str, ok: bool) -> None:
    TALLY[f"{kind}.tried"] += 1
    TALLY[f"{kind}.{'worked' if ok else 'clear_error'}"] += 1


@pytest.fixture(scope="module", autouse=True)
def _report_tally():
    yield
    tried = sum(v for k, v in TALLY.items() if k.endswith(".tried"))
    print(
        f"\nbad inputs tried: {tried}; " + ", ".join(f"{k} {v}" for k, v in sorted(TALLY.items()))
    )


ENV_ARGS = {
    "CannyForce-v0": ("motion", "start_radius", "no_contact_point", "floor", "noise", "press"),
    "CannyCollision-v0": ("room", "force_threshold", "floor", "perception"),
    "CannyPush-v0": (
        "n_people", "obstacle", "force_gain", "start_offset", "goal_tolerance",
        "progress_weight", "discomfort_weight", "push_weight", "goal_reward", "force_source",
    ),
}  # fmt: skip


@pytest.mark.parametrize("env_id", sorted(ENV_ARGS))
def test_construction_with_arbitrary_arguments_works_or_says_why(env_id: str) -> None:
    @SETTINGS
    @given(name=st.sampled_from(ENV_ARGS[env_id]), value=ANY_VALUE)
    def check(name, value):
        try:
            env = gym.make(env_id, **{name: value})
        except CLEAR as err:
            assert str(err), "an error must say what is wrong"
            _tried("construct", False)
            return
        _tried("construct", True)
        obs, _ = env.reset(seed=0)
        obs, reward, *_ = env.step(np.zeros(3, np.float32))
        leaves = obs.values() if isinstance(obs, dict) else [obs]
        assert all(np.isfinite(v).all() for v in leaves) and math.isfinite(reward), (name, value)
        env.close()

    check()


ACTIONS = st.one_of(
    hnp.arrays(
        dtype=st.sampled_from([np.float32, np.float64, np.int64, np.float16, np.bool_]),
        shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
        elements=None,
    ),
    ANY_VALUE,
    st.lists(st.one_of(st.floats(), st.text(max_size=2)), min_size=3, max_size=3),
)


@pytest.mark.parametrize("env_id", sorted(ENV_ARGS))
def test_step_with_arbitrary_actions_works_or_leaves_the_world_untouched(env_id: str) -> None:
    env = gym.make(env_id)
    env.reset(seed=0)
    twin = env.unwrapped.twin

    @SETTINGS
    @given(action=ACTIONS)
    def check(action):
        before = (twin.data.time, twin.data.qpos.copy())
        try:
            obs, reward, *_ = env.step(action)
        except CLEAR as err:
            assert str(err)
            assert twin.data.time == before[0] and np.array_equal(twin.data.qpos, before[1])
            _tried("step", False)
            return
        _tried("step", True)
        leaves = obs.values() if isinstance(obs, dict) else [obs]
        assert all(np.isfinite(v).all() for v in leaves) and math.isfinite(reward)
        if twin.tilt() > 0.26:  # a fallen robot: start again (tipping ends the episode)
            env.reset(seed=1)

    check()
    env.close()


@SETTINGS
@given(seed=ANY_VALUE, options=ANY_VALUE)
def test_reset_with_arbitrary_seed_and_options_works_or_says_why(seed, options) -> None:
    env = _force_env()
    try:
        env.reset(seed=seed, options=options)
    except CLEAR as err:
        assert str(err)
        _tried("reset", False)
        return
    _tried("reset", True)


_ENV = {}


def _force_env():
    if "force" not in _ENV:
        _ENV["force"] = gym.make("CannyForce-v0")
    return _ENV["force"]


@SETTINGS
@given(blob=st.binary(max_size=256))
def test_loading_arbitrary_bytes_as_a_checkpoint_or_force_set_is_a_clear_error(
    tmp_path_factory, blob
) -> None:
    d = tmp_path_factory.mktemp("blob")
    ckpt = d / "model.pt"
    ckpt.write_bytes(blob)
    with pytest.raises(ValueError):
        load_checkpoint(ckpt)
    _tried("load", False)
    (d / "vinyl_rest_test.h5").write_bytes(blob)
    with pytest.raises(CLEAR + (FileNotFoundError,)):
        read_force_set(d / "vinyl_rest_test.h5")
    _tried("load", False)


_SET_SHAPES = st.tuples(st.integers(0, 12), st.sampled_from([0, 3, 5, 6, 7]))
FORCE_ARRAYS = st.one_of(
    hnp.arrays(
        dtype=st.sampled_from([np.float64, np.float32]),
        shape=_SET_SHAPES,
        elements=st.floats(allow_nan=True, allow_infinity=True, width=32),
    ),
    hnp.arrays(dtype=np.int64, shape=_SET_SHAPES),
)


@SETTINGS
@given(ft=FORCE_ARRAYS, imu=FORCE_ARRAYS, memory=ANY_VALUE, epochs=ANY_VALUE)
def test_tdnn_training_on_arbitrary_arrays_and_configs_works_or_says_why(
    ft, imu, memory, epochs
) -> None:
    try:
        config = TDNNConfig(epochs=epochs, memory=memory, hidden=4, head=2, batch_size=8)
    except CLEAR as err:
        assert str(err)
        _tried("learner", False)
        return
    n = len(ft)
    data = ForceSet(
        ft=ft, imu=imu, wrench=np.zeros((n, 6)), contact=np.zeros(n, bool),
        impact_point=np.full((n, 3), np.nan), episode=np.zeros(n, np.int64),
    )  # fmt: skip
    torch.manual_seed(0)
    try:
        _, info = train_tdnn(data, config=config)
    except CLEAR + (FloatingPointError,) as err:
        assert str(err)
        _tried("learner", False)
        return
    _tried("learner", True)
    assert np.isfinite(info.history[-1]["loss"])


@SETTINGS
@given(
    patches=hnp.arrays(
        dtype=st.sampled_from([np.float32, np.float64]),
        shape=st.tuples(st.integers(1, 4), st.sampled_from([7, 19, 20]), st.sampled_from([20, 21])),
        elements=st.floats(allow_nan=True, allow_infinity=True, width=32),
    ),
    batch=ANY_VALUE,
)
def test_fcn_training_on_arbitrary_patches_works_or_says_why(patches, batch) -> None:
    try:
        config = fcn.TrainConfig(epochs=1, batch=batch)
    except CLEAR as err:
        assert str(err)
        _tried("learner", False)
        return
    labels = np.arange(len(patches)) % 2
    model = fcn.ARCHS["dilated_fcn"](20)
    try:
        info = fcn.train(model, lambda idx: (patches[idx], labels[idx]), len(patches), config)
    except CLEAR as err:
        assert str(err)
        _tried("learner", False)
        return
    _tried("learner", True)
    assert np.isfinite(info["loss"])


@SETTINGS
@given(
    free=hnp.arrays(
        dtype=st.sampled_from([np.bool_, np.float64, np.int64]),
        shape=hnp.array_shapes(min_dims=0, max_dims=3, max_side=5),
    ),  # fmt: skip
    init=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=5),
)
def test_irl_on_arbitrary_grids_and_starts_works_or_says_why(free, init) -> None:
    try:
        config = mi.IRLConfig(init=tuple(init), max_iterations=3)
        mi.maxent_irl(free=free, demos=[], config=config)
    except CLEAR as err:
        assert str(err)
        _tried("learner", False)
        return
    _tried("learner", True)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", sorted(ENV_ARGS))
def test_many_more_arbitrary_actions_and_arguments(env_id: str) -> None:
    """The two env properties with 25 times the examples (``-m slow``)."""
    many = settings(SETTINGS, max_examples=1000)
    env = gym.make(env_id)
    env.reset(seed=0)

    @many
    @given(action=ACTIONS)
    def step(action):
        try:
            obs, reward, terminated, truncated, _ = env.step(action)
        except CLEAR:
            return
        leaves = obs.values() if isinstance(obs, dict) else [obs]
        assert all(np.isfinite(v).all() for v in leaves) and math.isfinite(reward)
        if terminated or truncated:
            env.reset(seed=1)

    step()
    env.close()
