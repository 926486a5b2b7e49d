"""The learner's augmentations: random image shifts (DrQ) and left-right reflected transitions (mirror).

Random shift (DrQ: Kostrikov, Yarats, Fergus 2021; DrQ-v2).

Each sample's images are padded by replicating their border pixels and cropped back at a random offset of up to
``pad`` pixels in each direction: a translation of a few pixels that leaves what the image shows unchanged. Trained
on such views, the critic cannot fit a value to one exact pixel pattern — the overfitting that makes image-based
critics learn far slower than state-based ones. All frames of one sample (the stacked T frames of a camera key,
and every image key of an observation) move by the same offset, so the motion between frames is kept. Only the
learner augments; actors see the camera image as it is.

Written here rather than taken from a library because it is a dozen lines of jnp on the learner's own uint8 layout
(``(B, ..., H, W, C)``), inside the jitted step; the image libraries for JAX (dm_pix, augmax) either shift the whole
batch by one offset or work on float images only.

Mirror (DUP: Abdolhosseini et al. 2019): a share of the batch's transitions replaced by their left-right
reflections, which the environment describes as plain arrays (``wildwalk.types.MirrorSpec``; the OP3 court's in
``wildwalk.task.mirror``): index-and-sign maps of flat vectors, image keys flipped along their width, actions mapped
through joint targets. Also hand-written: it is a gather and a where per key.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax
import jax.numpy as jnp

from wildwalk.types import MirrorSpec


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


def mirror_vectors(x: jax.Array, index: jax.Array, sign: jax.Array, flip: jax.Array) -> jax.Array:
    """(B, D) -> the same, rows where ``flip`` reflected: sign · x[..., index]."""
    return jnp.where(flip[:, None], x[:, index] * sign, x)


def mirror_images(images: jax.Array, flip: jax.Array) -> jax.Array:
    """(B, ..., H, W, C) uint8 -> the same, samples where ``flip`` mirrored left-right (width axis)."""
    shape = (flip.shape[0],) + (1,) * (images.ndim - 1)
    return jnp.where(flip.reshape(shape), jnp.flip(images, axis=-2), images)


def mirror_actions(action: jax.Array, spec: MirrorSpec, flip: jax.Array) -> jax.Array:
    """(B, A) in [-1, 1] -> the actions that command the mirrored joint targets, rows where ``flip``.

    Actions scale piecewise linearly about a centre pose (0 ↦ centre, ±1 ↦ the range ends), and the OP3's centre
    (walk-ready) is not exactly symmetric (head pan 0.04 rad), so the map goes through joint targets rather than
    flipping action signs: a → targets → reflected targets → action."""
    lo, hi, c = (jnp.asarray(v) for v in (spec.action_lower, spec.action_upper, spec.action_center))
    target = jnp.where(action >= 0, c + action * (hi - c), c + action * (c - lo))
    mirrored = target[:, spec.action_index] * jnp.asarray(spec.action_sign)
    up = jnp.where(hi > c, (mirrored - c) / jnp.where(hi > c, hi - c, 1.0), 0.0)
    down = jnp.where(c > lo, (mirrored - c) / jnp.where(c > lo, c - lo, 1.0), 0.0)
    out = jnp.clip(jnp.where(mirrored >= c, up, down), -1.0, 1.0)
    return jnp.where(flip[:, None], out, action)


def mirror_transitions(observation: Mapping[str, jax.Array], action: jax.Array,
                       next_observation: Mapping[str, jax.Array], spec: MirrorSpec, key: jax.Array,
                       probability: float):
    """Each sample of a batch reflected (o, a, o' together) with ``probability``.
    Returns (observation, action, next_observation)."""
    flip = jax.random.bernoulli(key, probability, (action.shape[0],))

    def reflect(obs):
        out = dict(obs)
        for k, index, sign in spec.vectors:
            out[k] = mirror_vectors(obs[k], jnp.asarray(index), jnp.asarray(sign), flip)
        for k in spec.images:
            out[k] = mirror_images(obs[k], flip)
        return out

    return reflect(observation), mirror_actions(action, spec, flip), reflect(next_observation)
