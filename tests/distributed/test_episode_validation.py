"""The learner's check on an episode from outside (``distributed.validation``), called directly: no gateway, no
TLS, milliseconds per test, so that ``make mutation`` can run it against every mutant of the module.

Each test names the mutations it fails on. What the check must do is the module's contract: refuse, naming the
field, whatever does not fit this run's spaces or would poison a gradient (wrong keys, shapes, dtypes, lengths,
non-finite or huge values, info fields of the wrong type), and accept everything a well-behaved robot sends —
including the edge cases it does send: actions exactly at ±1, terminated steps (discount 0), an episode exactly
as long as the env allows, a sensor-fault episode holding the NaN frame that ended it.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from wildwalk.distributed.validation import (MAX_ABS_OBSERVATION, MAX_ABS_REWARD, MAX_INFO_BYTES, MAX_TEXT,
                                             EpisodeRejected, EpisodeSpec, check_info, max_episode_steps)
from wildwalk.types import Episode

OBS, ACT = 3, 2
SPEC = EpisodeSpec({"proprio": ((OBS,), "float32"), "pixels": ((2, 2), "uint8")}, ACT, max_steps=10)


def episode(steps: int = 5, **change) -> Episode:
    rng = np.random.default_rng(steps)
    fields = dict(
        observations={"proprio": rng.uniform(-1, 1, (steps + 1, OBS)).astype(np.float32),
                      "pixels": np.zeros((steps + 1, 2, 2), np.uint8)},
        actions=rng.uniform(-1, 1, (steps, ACT)).astype(np.float32),
        rewards=rng.uniform(-1, 1, steps).astype(np.float32),
        discounts=np.ones(steps, np.float32),
        info={"episode_id": "e", "robot": "lab-op3", "location": "lab", "policy_version": 3, "terminated": False,
              "final_info": {"experiment_time": 1.5, "fell": False}})
    fields.update(change)
    return Episode(**fields)


def refused(ep: Episode, spec: EpisodeSpec = SPEC) -> str:
    with pytest.raises(EpisodeRejected) as info:
        spec.check(ep)
    return str(info.value)


# --- what a well-behaved robot sends is accepted ----------------------------------------------------------------


def test_a_plain_episode_and_the_edge_cases_a_robot_does_send_are_accepted():
    """Mutations killed: the action bounds' ``<`` / ``>`` → ``<=`` / ``>=`` (actions at exactly ±1, the scaler's
    range ends, refused); the discount test's constants (0 → 1, 1 → 2) or ``&`` → ``|`` (a terminated step or
    any step refused); the length limit ``>`` → ``>=`` (an episode as long as the env allows refused);
    ``len == 0`` → ``== 1`` (a one-step episode refused); the reward and observation bounds ``>`` → ``>=``."""
    SPEC.check(episode())
    ends = np.array([[-1.0, 1.0]] * 5, np.float32)
    terminated = np.array([1, 1, 1, 1, 0], np.float32)
    SPEC.check(episode(actions=ends, discounts=terminated))
    SPEC.check(episode(steps=10))  # exactly max_steps
    SPEC.check(episode(steps=1))
    at_bounds = episode()
    at_bounds.rewards[:] = [MAX_ABS_REWARD, -MAX_ABS_REWARD, 0.0, 1.0, -1.0]
    at_bounds.observations["proprio"][0] = [MAX_ABS_OBSERVATION, -MAX_ABS_OBSERVATION, 0.0]
    SPEC.check(at_bounds)


def test_a_spec_without_a_length_limit_accepts_any_length():
    """Mutation killed: ``max_steps is not None`` → ``is None`` (a comparison with None: TypeError)."""
    spec = EpisodeSpec(SPEC.observations, ACT)
    spec.check(episode(steps=50))


def test_a_sensor_fault_episode_may_hold_the_non_finite_frame_that_ended_it():
    """Stored so that nothing is lost (the runner never inserts it into replay); the same episode unflagged is
    refused. Mutations killed: the ``invalid`` key misspelt or its default ``False`` → ``True`` (then every
    episode would skip the finiteness and range checks)."""
    nan = episode()
    nan.observations["proprio"][-1] = np.nan
    nan.info["invalid"] = True
    SPEC.check(nan)
    nan.info["invalid"] = False
    assert "non-finite" in refused(nan)
    del nan.info["invalid"]
    assert "non-finite" in refused(nan)


# --- what does not fit the run is refused, naming the field ------------------------------------------------------


def test_wrong_keys_shapes_dtypes_and_action_sizes_are_refused_by_name():
    """Mutations killed: each comparison inverted or dropped; the per-step shape taken from ``shape[2:]``."""
    ep = episode()
    del ep.observations["pixels"]
    assert "observation keys" in refused(ep)
    ep = episode()
    ep.observations["extra"] = np.zeros((6, 1), np.float32)
    assert "observation keys" in refused(ep)
    assert "per-step shape (4,)" in refused(episode(observations={
        "proprio": np.zeros((6, 4), np.float32), "pixels": np.zeros((6, 2, 2), np.uint8)}))
    assert "per-step shape (2, 3)" in refused(episode(observations={
        "proprio": np.zeros((6, 3), np.float32), "pixels": np.zeros((6, 2, 3), np.uint8)}))
    assert "dtype float64" in refused(episode(observations={
        "proprio": np.zeros((6, 3), np.float64), "pixels": np.zeros((6, 2, 2), np.uint8)}))
    assert "actions have 3 dimensions" in refused(episode(actions=np.zeros((5, 3), np.float32)))
    assert "inconsistent episode" in refused(episode(rewards=np.zeros(4, np.float32)))
    assert "no steps" in refused(episode(steps=0))
    assert "episode length 11 steps" in refused(episode(steps=11))


@pytest.mark.parametrize("where, value, named", [
    ("actions", -1.01, "actions must lie in [-1, 1]"),
    ("actions", 1.01, "actions must lie in [-1, 1]"),
    ("rewards", 1.01 * MAX_ABS_REWARD, "rewards must lie in"),
    ("rewards", -1.01 * MAX_ABS_REWARD, "rewards must lie in"),
    ("proprio", 1.01 * MAX_ABS_OBSERVATION, "observation 'proprio' holds values beyond"),
    ("proprio", -1.01 * MAX_ABS_OBSERVATION, "observation 'proprio' holds values beyond"),
    ("discounts", 0.5, "discounts must be 0"),
    ("discounts", 2.0, "discounts must be 0"),
    ("actions", np.inf, "actions holds non-finite"),
    ("rewards", np.nan, "rewards holds non-finite"),
])
def test_out_of_range_values_are_refused(where, value, named):
    """One value out of range on one step is enough. Mutations killed: ``or`` → ``and`` between the two action
    bounds, the float-kind test of the observation bound misspelt, ``np.abs`` dropped from the reward or
    observation bound, the action bounds' defaults moved (−1 → −2, 1 → 2)."""
    ep = episode()
    array = ep.observations["proprio"] if where == "proprio" else getattr(ep, where)
    array.reshape(-1)[3] = value
    assert named in refused(ep)


def test_the_action_bounds_are_the_specs():
    """A spec for a wider action space (a Gymnasium env's own Box) accepts what that space allows, and nothing
    beyond it. Mutations killed: the bounds compared against the defaults instead of the spec's fields."""
    wide = EpisodeSpec(SPEC.observations, ACT, action_low=-2.0, action_high=3.0)
    wide.check(episode(actions=np.array([[-2.0, 3.0]] * 5, np.float32)))
    assert "actions must lie in [-2, 3]" in refused(episode(actions=np.array([[-2.5, 0.0]] * 5, np.float32)), wide)
    assert "actions must lie in [-2, 3]" in refused(episode(actions=np.array([[0.0, 3.5]] * 5, np.float32)), wide)


# --- the spec from a run's spaces --------------------------------------------------------------------------------


def test_a_spec_from_spaces_keeps_shapes_dtypes_and_finite_action_bounds():
    """Mutations killed: the action size not the product of the shape; the per-step shape or dtype mangled; an
    infinite Box's bounds kept (``and`` → ``or``, or the ±1 replacement moved to ±2)."""
    obs = gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-np.inf, np.inf, (OBS,), np.float32),
                                 "pixels": gymnasium.spaces.Box(0, 255, (2, 2), np.uint8)})
    spec = EpisodeSpec.from_spaces(obs, gymnasium.spaces.Box(-2.0, 2.0, (1, ACT), np.float32), max_steps=7)
    assert spec == EpisodeSpec({"proprio": ((OBS,), "float32"), "pixels": ((2, 2), "uint8")}, ACT, -2.0, 2.0, 7)
    unbounded = EpisodeSpec.from_spaces(obs, gymnasium.spaces.Box(-np.inf, np.inf, (ACT,), np.float32))
    assert (unbounded.action_low, unbounded.action_high, unbounded.max_steps) == (-1.0, 1.0, None)
    half = EpisodeSpec.from_spaces(obs, gymnasium.spaces.Box(np.array([-1.0, -1.0]), np.array([1.0, np.inf]),
                                                             dtype=np.float64))
    assert (half.action_low, half.action_high) == (-1.0, 1.0)  # one infinite end: the policy's own [-1, 1]
    low_open = EpisodeSpec.from_spaces(obs, gymnasium.spaces.Box(np.array([-np.inf, -3.0]), np.array([3.0, 3.0]),
                                                                 dtype=np.float64))
    assert (low_open.action_low, low_open.action_high) == (-1.0, 1.0)


def test_the_longest_episode_is_the_envs_own_limit():
    """The OP3 task's ``max_episode_steps``, a Gymnasium env's registered limit, or (none registered) the run's step
    target. Mutations killed: the env name misspelt (``op3-court``, the ``gym:`` prefix), the registered limit
    ignored, ``for_run`` not passing the limit."""
    from wildwalk.config import RunConfig

    config = RunConfig()
    assert config.train.env == "op3-court"
    op3 = config.replace("task", max_episode_steps=321)
    assert max_episode_steps(op3) == 321
    pendulum = config.replace("train", env="gym:Pendulum-v1", steps=5000)
    assert max_episode_steps(pendulum) == 200  # Pendulum-v1 is registered with 200 steps
    if "wildwalk-test-unlimited-v0" not in gymnasium.registry:
        gymnasium.register("wildwalk-test-unlimited-v0", entry_point="gymnasium.envs.classic_control:PendulumEnv")
    unlimited = config.replace("train", env="gym:wildwalk-test-unlimited-v0", steps=4321)
    assert max_episode_steps(unlimited) == 4321
    unknown = config.replace("train", env="gym:NoSuchEnv-v9", steps=777)
    assert max_episode_steps(unknown) == 777
    obs = gymnasium.spaces.Dict({"proprio": gymnasium.spaces.Box(-1, 1, (OBS,), np.float32)})
    spec = EpisodeSpec.for_run(pendulum, obs, gymnasium.spaces.Box(-1, 1, (ACT,), np.float32))
    assert spec.max_steps == 200 and spec.action_dim == ACT


# --- info ---------------------------------------------------------------------------------------------------------


def test_info_must_be_a_small_finite_json_object():
    """Mutations killed: the object check inverted; ``allow_nan=False`` → ``True`` (a NaN in the info would be
    written as invalid JSON); the size bound ``>`` → ``>=`` (an info of exactly the limit refused) or dropped."""
    for bad, named in ((["not", "an", "object"], "info must be a JSON object"),
                       ({"x": float("nan")}, "not finite JSON"),
                       ({"x": float("inf")}, "not finite JSON"),
                       ({"x": object()}, "not finite JSON"),
                       ({"x": "y" * MAX_INFO_BYTES}, "over the limit")):
        with pytest.raises(EpisodeRejected, match=named):
            check_info(bad)
    filler = '{"x": ""}'
    exact = {"x": "y" * (MAX_INFO_BYTES - len(filler))}
    check_info(exact)  # exactly the limit: accepted
    exact["x"] += "y"
    with pytest.raises(EpisodeRejected, match="over the limit"):
        check_info(exact)
    with pytest.raises(EpisodeRejected, match="info must be a JSON object"):
        SPEC.check(episode(info=[1, 2]))


# Every info field the learner reads, a value of the right type, and one of a wrong type: an int where a bool
# belongs (and a bool where an int belongs: bool is an int to isinstance), a number where text belongs.
INFO_FIELDS = [
    ("episode_id", "ep-1", 17), ("actor", 3, 1.5), ("actor", "a-1", True), ("robot", "lab-op3", 0),
    ("location", None, 1), ("location", "lab", ["lab"]), ("fault", None, 0.0), ("fault", "imu", {"imu": 1}),
    ("policy_version", 4, True), ("policy_version", 4, 4.0), ("terminated", True, 1), ("truncated", False, 0),
    ("invalid", False, "false"), ("eval", False, 0), ("deterministic", True, 1.0), ("final_info", {}, []),
    ("step_info_mean", {"x": 1.0}, 1.0), ("reset_info", {}, "x"),
]


@pytest.mark.parametrize("key, good, bad", INFO_FIELDS)
def test_each_info_field_the_learner_reads_must_have_its_type(key, good, bad):
    """Each field is checked on its own, whichever fields come before it in the table. Mutations killed: any
    field's name misspelt in the table (that field then goes unchecked), ``continue`` → ``break`` at an absent
    field, the type test's ``or`` / ``and`` swapped, ``bool not in`` → ``bool in``."""
    check_info({key: good})
    check_info({"episode_id": "e", key: good})
    with pytest.raises(EpisodeRejected, match=rf"info\.{key} must be"):
        check_info({key: bad})


@pytest.mark.parametrize("key", ["episode_id", "robot", "location", "fault", "actor"])
def test_info_texts_are_bounded(key):
    """Mutations killed: the text bound ``>`` → ``>=`` (a text of exactly the limit refused), its ``and`` → ``or``
    (every non-text field measured with ``len``), the bound dropped."""
    check_info({key: "x" * MAX_TEXT})
    with pytest.raises(EpisodeRejected, match=rf"info\.{key} is {MAX_TEXT + 1} characters"):
        check_info({key: "x" * (MAX_TEXT + 1)})


@pytest.mark.parametrize("key", ["final_info", "step_info_mean", "reset_info"])
def test_the_scalar_maps_hold_numbers_and_booleans_with_bounded_names(key):
    """The learner averages these into metrics rows. Mutations killed: a map's name misspelt (it then goes
    unchecked), the ``or`` → ``and`` between the name bound and the type test, the name bound ``>`` → ``>=``, the
    type test inverted."""
    check_info({key: {"a": 1, "b": 2.5, "c": True, "n" * MAX_TEXT: 0.0}})
    for bad in ({"a": "soon"}, {"a": None}, {"a": [1.0]}, {"n" * (MAX_TEXT + 1): 1.0}):
        with pytest.raises(EpisodeRejected, match=rf"info\.{key}\["):
            check_info({key: bad})
    assert "info." + key in refused(episode(info={"episode_id": "e", key: {"a": "x"}}))



def test_a_spec_cannot_be_changed_once_made():
    """One spec checks every robot's uploads, from the gateway's threads, for the whole run: a spec changed in
    place (a wider action bound, no length limit) would silently change what the run accepts. Mutation killed:
    ``frozen=True`` → ``False``."""
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        SPEC.max_steps = None
    assert dataclasses.replace(SPEC, max_steps=None).max_steps is None and SPEC.max_steps == 10
