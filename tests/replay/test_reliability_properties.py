"""Property: whatever random arrays, dtypes, shapes and lengths are thrown at the episode check and the store,
what they accept is finite, in range and trainable — after a round trip through the disk, as a resumed run reads
it — and what they refuse is refused with a ValueError (never another exception, never a partial file)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from wildwalk.distributed.validation import MAX_ABS_OBSERVATION, MAX_ABS_REWARD, EpisodeRejected, EpisodeSpec
from wildwalk.replay import EpisodeStore, ReplayBuffer
from wildwalk.types import Episode

OBS_DIM, ACT_DIM, MAX_STEPS = 3, 2, 40
SPEC = EpisodeSpec({"proprio": ((OBS_DIM,), "float32")}, ACT_DIM, max_steps=MAX_STEPS)

DTYPES = st.sampled_from([np.float32, np.float64, np.float16, np.int32, np.uint8, np.bool_, np.complex64,
                          np.dtype("U3"), np.dtype("S2")])
EDGE_FLOATS = st.sampled_from([0.0, 1.0, -1.0, 0.5, np.nan, np.inf, -np.inf, 1e30, -1e30, 1e-40, 3.5e38, 1.0001])


@st.composite
def arrays(draw, length: int, width: int | None):
    """Mostly plausible arrays, with every kind of wrongness mixed in: dtype, length, width, values."""
    dtype = draw(st.one_of(st.just(np.float32), DTYPES))
    n = draw(st.one_of(st.just(length), st.integers(0, MAX_STEPS + 3)))
    shape = (n,) if width is None else (n, draw(st.one_of(st.just(width), st.integers(0, 4))))
    if np.dtype(dtype).kind in "US":
        return np.full(shape, draw(st.sampled_from(["nan", "1", "x"])), dtype)
    if np.dtype(dtype).kind == "c":
        return np.full(shape, complex(draw(EDGE_FLOATS), 1.0), dtype)
    base = draw(hnp.arrays(np.float64, shape, elements=st.floats(-1.0, 1.0)))
    if draw(st.booleans()) and base.size:
        flat = base.reshape(-1)
        flat[draw(st.integers(0, flat.size - 1))] = draw(EDGE_FLOATS)
    with np.errstate(all="ignore"):
        return base.astype(dtype)


@st.composite
def episodes(draw):
    t = draw(st.integers(0, MAX_STEPS + 5))
    discounts = draw(st.one_of(arrays(t, None), st.just(np.ones(t, np.float32))))
    info = draw(st.fixed_dictionaries({"episode_id": st.text(max_size=8)},
                                      optional={"invalid": st.booleans(), "policy_version": st.integers(-1, 5)}))
    return Episode(observations={"proprio": draw(arrays(t + 1, OBS_DIM))}, actions=draw(arrays(t, ACT_DIM)),
                   rewards=draw(arrays(t, None)), discounts=discounts, info=info)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                     HealthCheck.too_slow])
@given(episode=episodes())
def test_whatever_is_accepted_is_finite_in_range_and_trainable(tmp_path_factory, episode):
    store = EpisodeStore(tmp_path_factory.mktemp("store"), compress=False)
    try:
        SPEC.check(episode)
        store.write(episode)
    except (EpisodeRejected, ValueError) as exc:
        assert str(exc) and "\n" not in str(exc)
        assert len(store) == 0 and not list(store.directory.iterdir())  # refused: nothing on disk
        return
    [loaded] = list(store.load_all())
    event("accepted" + (" invalid" if loaded.info.get("invalid") else ""))
    SPEC.check(loaded)  # what was accepted is still accepted when a resumed run reads it back
    assert 1 <= len(loaded) <= MAX_STEPS
    assert loaded.actions.shape == (len(loaded), ACT_DIM) and loaded.observations["proprio"].dtype == np.float32
    if loaded.info.get("invalid", False):
        return  # stored so that nothing is lost, never inserted into replay
    for value in (loaded.actions, loaded.rewards, loaded.discounts, loaded.observations["proprio"]):
        assert np.all(np.isfinite(value))
    assert np.all(np.abs(loaded.actions) <= 1.0) and np.all(np.abs(loaded.rewards) <= MAX_ABS_REWARD)
    assert np.all(np.abs(loaded.observations["proprio"]) <= MAX_ABS_OBSERVATION)
    assert set(np.unique(loaded.discounts)) <= {0.0, 1.0}
    replay = ReplayBuffer(1000, n_step=3, discount=0.99)
    replay.insert(loaded)
    batch = replay.sample(8)
    for value in (batch.action, batch.reward, batch.discount, batch.observation["proprio"],
                  batch.next_observation["proprio"]):
        assert np.all(np.isfinite(value))
