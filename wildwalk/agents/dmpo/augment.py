"""Random-shift image augmentation for the learner (DrQ: Kostrikov, Yarats, Fergus 2021; DrQ-v2).

Each sample's images are padded by replicating their border pixels and cropped back at a random offset of up to
``pad`` pixels in each direction: a translation of a few pixels that leaves what the image shows unchanged. Trained
on such views, the critic cannot fit a value to one exact pixel pattern — the overfitting that makes image-based
critics learn far slower than state-based ones. All frames of one sample (the stacked T frames of a camera key,
and every image key of an observation) move by the same offset, so the motion between frames is kept. Only the
learner augments; actors see the camera image as it is.

Written here rather than taken from a library because it is a dozen lines of jnp on the learner's own uint8 layout
(``(B, ..., H, W, C)``), inside the jitted step; the image libraries for JAX (dm_pix, augmax) either shift the whole
batch by one offset or work on float images only.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax
import jax.numpy as jnp


def random_shift(images: jax.Array, offsets: jax.Array, pad: int) -> jax.Array:
    """(B, ..., H, W, C) -> the same shape and dtype, sample b shifted so that its output pixel (i, j) is the input
    pixel (i + offsets[b, 0] - pad, j + offsets[b, 1] - pad), borders replicated. ``offsets`` (B, 2) ints in
    [0, 2·pad]."""
    if pad == 0:
        return images
    h, w = images.shape[-3], images.shape[-2]
    widths = [(0, 0)] * (images.ndim - 3) + [(pad, pad), (pad, pad), (0, 0)]
    padded = jnp.pad(images, widths, mode="edge")

    def crop(sample, offset):  # sample: (..., H + 2p, W + 2p, C)
        start = [0] * (sample.ndim - 3) + [offset[0], offset[1], 0]
        return jax.lax.dynamic_slice(sample, start, (*sample.shape[:-3], h, w, sample.shape[-1]))

    return jax.vmap(crop)(padded, offsets)


def shift_observation(observation: Mapping[str, jax.Array], image_keys: tuple[str, ...], key: jax.Array,
                      pad: int) -> dict[str, jax.Array]:
    """The observation dict with every image key shifted by one random offset per sample (the same offset for all
    image keys of a sample); other keys unchanged."""
    out = dict(observation)
    if pad == 0 or not image_keys:
        return out
    batch = observation[image_keys[0]].shape[0]
    offsets = jax.random.randint(key, (batch, 2), 0, 2 * pad + 1)
    for k in image_keys:
        out[k] = random_shift(observation[k], offsets, pad)
    return out
