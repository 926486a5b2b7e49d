"""The learner's check on an episode from outside (``distributed.validation``), called directly: no gateway, no
TLS, milliseconds per test, so that ``make mutation`` can run it against every mutant of the module.

Each test names the mutations it fails on. What the check must do is the module's contract: refuse, naming the
field, whatever does not fit this run's spaces or would poison a gradient (wrong keys, shapes, dtypes, lengths,
non-finite or huge values, info fields of the wrong type), and accept everything a well-behaved robot sends —
including the edge cases it does send: actions exactly at ±1, terminated steps (discount 0), an episode exactly
as long as the env allows, a sensor-fault episode holding the NaN frame that ended it.

Each refusal's message is checked whole (``==`` or ``re.fullmatch``), with the values it reports: the message is
what a robot's operator reads (the gateway returns it as the gRPC status, README "Security"), so a refusal that
names the wrong field or value, or wraps the words in anything else, fails. The bounds are checked at the values
README promises robots (±1e3 rewards, ±1e6 float observations, texts ≤ 256 characters, info ≤ 64 KiB), written
out here rather than imported, so a bound moved in the module fails against the published one.
"""

from __future__ import annotations

import json
import re

import gymnasium
import numpy as np
import pytest

from wildwalk.distributed.validation import (MAX_ABS_OBSERVATION, MAX_ABS_REWARD, EpisodeRejected, EpisodeSpec,
                                             check_info, max_episode_steps)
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
    expected = ("observation 'proprio' holds non-finite values (NaN or inf); an episode ended by a sensor fault "
                "must carry info.invalid=true")
    assert refused(nan) == expected
    del nan.info["invalid"]
    assert refused(nan) == expected


# --- what does not fit the run is refused, naming the field ------------------------------------------------------


def test_wrong_keys_shapes_dtypes_and_action_sizes_are_refused_by_name():
    """Each refusal's whole message, with the values it reports. Mutations killed: each comparison inverted or
    dropped; the per-step shape taken from ``shape[2:]``; every one of these messages decorated (``"XX…XX"`` on
    either f-string part: the keys, shape, dtype, action-size, inconsistency, no-steps and length refusals)."""
    ep = episode()
    del ep.observations["pixels"]
    assert refused(ep) == "observation keys ['proprio'] differ from this run's ['pixels', 'proprio']"
    ep = episode()
    ep.observations["extra"] = np.zeros((6, 1), np.float32)
    assert refused(ep) == "observation keys ['extra', 'pixels', 'proprio'] differ from this run's ['pixels', 'proprio']"
    assert refused(episode(observations={"proprio": np.zeros((6, 4), np.float32),
                                         "pixels": np.zeros((6, 2, 2), np.uint8)})) \
        == "observation 'proprio' has per-step shape (4,), this run expects (3,)"
    assert refused(episode(observations={"proprio": np.zeros((6, 3), np.float32),
                                         "pixels": np.zeros((6, 2, 3), np.uint8)})) \
        == "observation 'pixels' has per-step shape (2, 3), this run expects (2, 2)"
    assert refused(episode(observations={"proprio": np.zeros((6, 3), np.float64),
                                         "pixels": np.zeros((6, 2, 2), np.uint8)})) \
        == "observation 'proprio' has dtype float64, this run expects float32"
    assert refused(episode(actions=np.zeros((5, 3), np.float32))) == "actions have 3 dimensions, this run expects 2"
    assert refused(episode(rewards=np.zeros(4, np.float32))) \
        == "inconsistent episode: rewards (4,) / discounts (5,) do not match T=5"
    assert refused(episode(steps=0)) == "episode has no steps"
    assert refused(episode(steps=11)) \
        == "episode length 11 steps is over this run's limit of 10 (its env's longest episode)"
    op3 = EpisodeSpec(SPEC.observations, ACT, max_steps=1000)  # the OP3 court's (README); the message groups thousands
    op3.check(episode(steps=1000))
    assert refused(episode(steps=1001), op3) \
        == "episode length 1,001 steps is over this run's limit of 1,000 (its env's longest episode)"


NON_FINITE = "{} holds non-finite values (NaN or inf); an episode ended by a sensor fault must carry info.invalid=true"


@pytest.mark.parametrize("where, value, message", [
    ("actions", -1.5, "actions must lie in [-1, 1], got values in [-1.5, 0]"),
    ("actions", 1.25, "actions must lie in [-1, 1], got values in [0, 1.25]"),
    ("rewards", 1010.0, "rewards must lie in [-1000, 1000], got 1010"),
    ("rewards", -1010.0, "rewards must lie in [-1000, 1000], got 1010"),
    ("rewards", 1000.5, "rewards must lie in [-1000, 1000], got 1000.5"),  # README's ±1e3, just past it
    ("proprio", 1.01e6, "observation 'proprio' holds values beyond ±1e+06"),
    ("proprio", -1.01e6, "observation 'proprio' holds values beyond ±1e+06"),
    ("proprio", 1.5e6, "observation 'proprio' holds values beyond ±1e+06"),  # README's ±1e6, well inside 2e6
    ("discounts", 0.5, "discounts must be 0 (termination) or 1"),
    ("discounts", 2.0, "discounts must be 0 (termination) or 1"),
    ("actions", np.inf, NON_FINITE.format("actions")),
    ("rewards", np.nan, NON_FINITE.format("rewards")),
])
def test_out_of_range_values_are_refused(where, value, message):
    """One value out of range on one step is enough, and the message says which array and what it holds.
    Mutations killed: ``or`` → ``and`` between the two action bounds, the float-kind test of the observation bound
    misspelt, ``np.abs`` dropped from the reward or observation bound, the action bounds' defaults moved (−1 → −2,
    1 → 2); the reward bound 1e3 → 1001 (1000.5 accepted) and the observation bound 1e6 → 2e6 (1.5e6 accepted,
    and either shows in its message); the action, reward, observation and discount messages decorated."""
    ep = episode(actions=np.zeros((5, ACT), np.float32))
    array = ep.observations["proprio"] if where == "proprio" else getattr(ep, where)
    array.reshape(-1)[3] = value
    assert refused(ep) == message


def test_the_reward_and_observation_bounds_are_the_published_ones_inclusive():
    """README promises robots rewards within ±1e3 and float observations within ±1e6 per step: exactly those are
    accepted. Mutations killed: with the test above, the bounds moved either way (1e3 → 1001 accepted 1000.5;
    a bound below the published one refuses these)."""
    ep = episode()
    ep.rewards[:2] = [1000.0, -1000.0]
    ep.observations["proprio"][0, :2] = [1e6, -1e6]
    SPEC.check(ep)


def test_the_action_bounds_are_the_specs():
    """A spec for a wider action space (a Gymnasium env's own Box) accepts what that space allows, and nothing
    beyond it. Mutations killed: the bounds compared against the defaults instead of the spec's fields."""
    wide = EpisodeSpec(SPEC.observations, ACT, action_low=-2.0, action_high=3.0)
    wide.check(episode(actions=np.array([[-2.0, 3.0]] * 5, np.float32)))
    assert refused(episode(actions=np.array([[-2.5, 0.0]] * 5, np.float32)), wide) \
        == "actions must lie in [-2, 3], got values in [-2.5, 0]"
    assert refused(episode(actions=np.array([[0.0, 3.5]] * 5, np.float32)), wide) \
        == "actions must lie in [-2, 3], got values in [0, 3.5]"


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


def _json_error(value) -> str:
    """What ``json`` itself says about a value it cannot write as finite JSON (its wording, not the module's)."""
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError) as exc:
        return str(exc)
    raise AssertionError(f"{value!r} is finite JSON")


def test_info_must_be_a_small_finite_json_object():
    """Whole messages. Mutations killed: the object check inverted; ``allow_nan=False`` → ``True`` (a NaN in the
    info would be written as invalid JSON); the size bound ``>`` → ``>=`` (an info of exactly the limit refused)
    or dropped; the three messages decorated (``"XX…XX"``)."""
    refusals = [(["not", "an", "object"], "info must be a JSON object, got list"),
                ("text", "info must be a JSON object, got str")]
    refusals += [({"x": v}, f"info is not finite JSON ({_json_error({'x': v})})")
                 for v in (float("nan"), float("inf"), object())]
    refusals.append(({"x": "y" * 70_000}, "info is 70,009 bytes of JSON, over the limit of 65,536"))
    for bad, message in refusals:
        with pytest.raises(EpisodeRejected) as info:
            check_info(bad)
        assert str(info.value) == message
    with pytest.raises(EpisodeRejected, match=r"^info must be a JSON object, got list$"):
        SPEC.check(episode(info=[1, 2]))


def test_the_info_size_limit_is_the_published_64_kib_inclusive():
    """README promises info ≤ 64 KiB: an info of exactly 65,536 bytes of JSON is accepted, one byte more refused,
    and the message says both sizes. Mutations killed: the size bound ``>`` → ``>=`` or dropped; ``64 << 10`` →
    ``65 << 10`` or ``64 << 11`` (65,537 bytes accepted, and the limit shown changes)."""
    filler = '{"x": ""}'
    exact = {"x": "y" * (65_536 - len(filler))}
    assert len(json.dumps(exact)) == 65_536
    check_info(exact)  # exactly the limit: accepted
    exact["x"] += "y"
    with pytest.raises(EpisodeRejected, match=r"^info is 65,537 bytes of JSON, over the limit of 65,536$"):
        check_info(exact)


# Every info field the learner reads, a value of the right type, one of a wrong type (an int where a bool
# belongs, a bool where an int belongs: bool is an int to isinstance, a number where text belongs), and the
# type(s) its refusal names: the types the learner reads it as (README: "info fields ... of the right type").
INFO_FIELDS = [
    ("episode_id", "ep-1", 17, "str"), ("actor", 3, 1.5, "str or int"), ("actor", "a-1", True, "str or int"),
    ("robot", "lab-op3", 0, "str"), ("location", None, 1, "str or NoneType"),
    ("location", "lab", ["lab"], "str or NoneType"), ("fault", None, 0.0, "str or NoneType"),
    ("fault", "imu", {"imu": 1}, "str or NoneType"), ("policy_version", 4, True, "int"),
    ("policy_version", 4, 4.0, "int"), ("terminated", True, 1, "bool"), ("truncated", False, 0, "bool"),
    ("invalid", False, "false", "bool"), ("eval", False, 0, "bool"), ("deterministic", True, 1.0, "bool"),
    ("final_info", {}, [], "dict"), ("step_info_mean", {"x": 1.0}, 1.0, "dict"), ("reset_info", {}, "x", "dict"),
]


@pytest.mark.parametrize("key, good, bad, types", INFO_FIELDS)
def test_each_info_field_the_learner_reads_must_have_its_type(key, good, bad, types):
    """Each field is checked on its own, whichever fields come before it in the table, and the refusal names the
    field, the type(s) it must have and the type it had. Mutations killed: any field's name misspelt in the table
    (that field then goes unchecked), ``continue`` → ``break`` at an absent field, the type test's ``or`` / ``and``
    swapped, ``bool not in`` → ``bool in``; the message decorated (``"XX…XX"`` on either part, or the type list
    joined with ``'XX or XX'``)."""
    check_info({key: good})
    check_info({"episode_id": "e", key: good})
    with pytest.raises(EpisodeRejected) as info:
        check_info({key: bad})
    assert re.fullmatch(rf"info\.{key} must be {types}, got {type(bad).__name__}", str(info.value))


@pytest.mark.parametrize("key", ["episode_id", "robot", "location", "fault", "actor"])
def test_info_texts_are_bounded(key):
    """README's limit of 256 characters, inclusive, and the whole message. Mutations killed: the text bound ``>`` →
    ``>=`` (a text of exactly the limit refused), its ``and`` → ``or`` (every non-text field measured with
    ``len``), the bound dropped; ``MAX_TEXT = 256`` → ``257`` (257 characters accepted); the message decorated."""
    check_info({key: "x" * 256})  # README: texts ≤ 256 characters
    for length, shown in ((257, "257"), (1234, "1,234")):
        with pytest.raises(EpisodeRejected, match=rf"^info\.{key} is {shown} characters, over the limit of 256$"):
            check_info({key: "x" * length})


@pytest.mark.parametrize("key", ["final_info", "step_info_mean", "reset_info"])
def test_the_scalar_maps_hold_numbers_and_booleans_with_bounded_names(key):
    """The learner averages these into metrics rows. The refusal names the map, the entry (a long name shortened
    to its first 40 characters, so the one-line message stays short) and the type it had. Mutations killed: a
    map's name misspelt (it then goes unchecked), the ``or`` → ``and`` between the name bound and the type test,
    the name bound ``>`` → ``>=``, the type test inverted; the message decorated (``"XX…XX"`` on either part) and
    the name shown cut at 41 characters instead of 40."""
    check_info({key: {"a": 1, "b": 2.5, "c": True, "n" * 256: 0.0}})
    for bad, name, got in (({"a": "soon"}, "a", "str"), ({"a": None}, "a", "NoneType"), ({"a": [1.0]}, "a", "list"),
                           ({"n" * 257: 1.0}, "n" * 40, "float"), ({"m" * 41 + "z": "x"}, "m" * 40, "str")):
        with pytest.raises(EpisodeRejected) as info:
            check_info({key: bad})
        assert str(info.value) == f"info.{key}['{name}'] must be a number or a boolean, got {got}"
    assert refused(episode(info={"episode_id": "e", key: {"a": "x"}})) \
        == f"info.{key}['a'] must be a number or a boolean, got str"



def test_a_spec_cannot_be_changed_once_made():
    """One spec checks every robot's uploads, from the gateway's threads, for the whole run: a spec changed in
    place (a wider action bound, no length limit) would silently change what the run accepts. Mutation killed:
    ``frozen=True`` → ``False``."""
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        SPEC.max_steps = None
    assert dataclasses.replace(SPEC, max_steps=None).max_steps is None and SPEC.max_steps == 10
