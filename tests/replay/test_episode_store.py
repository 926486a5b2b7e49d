"""The durable store: round trip, collection order, and corrupt or truncated files skipped with a named warning."""

import numpy as np
import pytest

from wildwalk.replay import CorruptEpisodeWarning, EpisodeStore
from wildwalk.types import Episode


def episode(i, length=4):
    return Episode(
        observations={"proprio": np.full((length + 1, 3), i, np.float32), "image": np.full((length + 1, 4, 4, 3), i, np.uint8)},
        actions=np.full((length, 2), 0.5, np.float32),
        rewards=np.arange(length, dtype=np.float32) + i,
        discounts=np.ones(length, np.float32),
        info={"episode_id": f"e{i}", "actor": 0, "policy_version": np.int64(i), "speed": np.float32(0.5)},
    )


@pytest.mark.parametrize("compress", [True, False])
def test_round_trip_in_order(tmp_path, compress):
    store = EpisodeStore(tmp_path / "episodes", compress=compress)
    for i in range(12):
        store.write(episode(i, length=i + 1))
    # a second store on the same directory (a resumed run) continues the numbering
    EpisodeStore(tmp_path / "episodes").write(episode(12))
    loaded = list(EpisodeStore(tmp_path / "episodes").load_all())
    assert [e.info["episode_id"] for e in loaded] == [f"e{i}" for i in range(13)]
    for i, e in enumerate(loaded[:12]):
        ref = episode(i, length=i + 1)
        assert len(e) == i + 1
        np.testing.assert_array_equal(e.observations["image"], ref.observations["image"])
        np.testing.assert_array_equal(e.rewards, ref.rewards)
        assert e.observations["image"].dtype == np.uint8
    # no temp files left behind
    assert not [p for p in (tmp_path / "episodes").iterdir() if p.name.startswith(".tmp")]


def test_corrupt_and_truncated_files_are_skipped_with_named_warning(tmp_path):
    store = EpisodeStore(tmp_path)
    paths = [store.write(episode(i)) for i in range(4)]
    data = paths[1].read_bytes()
    paths[1].write_bytes(data[: len(data) // 2])  # truncated
    paths[2].write_bytes(b"not a zip file at all")  # garbage
    (tmp_path / ".tmp-ep-0000000009-deadbeef.npz").write_bytes(b"half-written")  # interrupted write: not an episode
    with pytest.warns(CorruptEpisodeWarning) as record:
        loaded = list(store.load_all())
    assert [e.info["episode_id"] for e in loaded] == ["e0", "e3"]
    messages = " ".join(str(w.message) for w in record)
    assert paths[1].name in messages and paths[2].name in messages
    # the cheap header scan a resumed run uses skips the garbage file too (the truncated one may keep its header)
    with pytest.warns(CorruptEpisodeWarning) as record:
        headers = list(store.headers())
    assert paths[2].name in " ".join(str(w.message) for w in record)
    assert [info["episode_id"] for _, _, info in headers][0] == "e0" and headers[-1][1] == 4
    assert paths[2] not in [p for p, _, _ in headers]


def test_inconsistent_shapes_refused_on_write(tmp_path):
    bad = episode(0)
    bad.rewards = bad.rewards[:-1]
    with pytest.raises(ValueError):
        EpisodeStore(tmp_path).write(bad)
    assert len(EpisodeStore(tmp_path)) == 0
