"""DrQ random shift of the learner's images: a translation of a few pixels, the same for every frame of a sample,
different across samples, borders replicated — and the learner's critic trains on it when asked.
(Catches a shift that scrambles pixels, moves stacked frames apart, shifts the whole batch alike, or is never
applied in the learner.)"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from wildwalk.agents.dmpo import DMPOAgent, DMPOConfig
from wildwalk.agents.dmpo.augment import random_shift, shift_observation
from wildwalk.errors import ConfigError
from wildwalk.types import Batch


def test_each_sample_moves_by_its_own_offset_with_borders_replicated():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (3, 2, 12, 10, 3), dtype=np.uint8)  # (B, T, H, W, C): two stacked frames
    offsets = jnp.array([[0, 0], [4, 4], [1, 3]])
    out = np.asarray(random_shift(jnp.asarray(images), offsets, pad=2))
    assert out.shape == images.shape and out.dtype == np.uint8
    # sample 1: offset (4, 4) with pad 2 = a shift by +2 rows, +2 columns: out[i, j] = in[i + 2, j + 2]
    np.testing.assert_array_equal(out[1, :, :-2, :-2], images[1, :, 2:, 2:])
    np.testing.assert_array_equal(out[1, :, -1, -1], images[1, :, -1, -1])  # beyond the edge: the edge pixel
    # sample 0: offset (0, 0) = a shift by -2, -2: out[i, j] = in[i - 2, j - 2], the top-left corner replicated
    np.testing.assert_array_equal(out[0, :, 2:, 2:], images[0, :, :-2, :-2])
    np.testing.assert_array_equal(out[0, :, 0, 0], images[0, :, 0, 0])
    # sample 2: offset (1, 3) = -1 row, +1 column; both frames alike
    np.testing.assert_array_equal(out[2, :, 1:, :-1], images[2, :, :-1, 1:])


def test_all_image_keys_of_a_sample_share_one_offset_and_proprio_is_untouched():
    rng = np.random.default_rng(1)
    img = jnp.asarray(rng.integers(0, 256, (64, 8, 8, 3), dtype=np.uint8))
    obs = {"left": img, "right": img, "proprio": jnp.ones((64, 5))}
    out = shift_observation(obs, ("left", "right"), jax.random.PRNGKey(0), pad=2)
    np.testing.assert_array_equal(np.asarray(out["left"]), np.asarray(out["right"]))
    assert out["proprio"] is obs["proprio"]
    moved = [not np.array_equal(np.asarray(out["left"][b]), np.asarray(img[b])) for b in range(64)]
    assert 40 <= sum(moved) < 64  # 1 in 25 offsets is (pad, pad) = no shift; the rest move
    assert shift_observation(obs, ("left",), jax.random.PRNGKey(0), pad=0)["left"] is img


SPACE = gymnasium.spaces.Dict({"pixels": gymnasium.spaces.Box(0, 255, (16, 16, 6), np.uint8),
                               "proprio": gymnasium.spaces.Box(-np.inf, np.inf, (5,), np.float32)})
ACTIONS = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
SMALL = DMPOConfig(encoder_channels=(4,), encoder_res_blocks=1, encoder_embedding=8, policy_hidden=(8,),
                   critic_hidden=(8,), num_samples=2, v_min=-10.0, v_max=10.0)


def test_the_learner_trains_the_encoder_on_shifted_images():
    rng = np.random.default_rng(2)

    def obs():
        return {"pixels": rng.integers(0, 256, (8, 16, 16, 6), dtype=np.uint8),
                "proprio": rng.standard_normal((8, 5)).astype(np.float32)}

    batch = Batch(obs(), rng.uniform(-1, 1, (8, 3)).astype(np.float32), np.ones(8, np.float32),
                  np.full(8, 0.9, np.float32), obs())
    encoders = {}
    for name, cfg in (("plain", SMALL), ("shift", SMALL.replace(image_shift=3))):
        agent = DMPOAgent(cfg, SPACE, ACTIONS, seed=0)
        m = agent.learner.step(batch)
        assert np.isfinite(m["critic_loss"]) and m["skipped_updates"] == 0
        encoders[name] = np.concatenate([np.ravel(x) for x in jax.tree.leaves(agent.learner.state.params["encoder"])])
    assert not np.allclose(encoders["plain"], encoders["shift"])


@pytest.mark.parametrize("pad", [-1, 1.5, True])
def test_a_shift_that_is_not_a_whole_number_of_pixels_is_refused(pad):
    with pytest.raises(ConfigError, match="image_shift"):
        SMALL.replace(image_shift=pad)
