"""Procedural textures: a new floor and wall look every episode, drawn from a location's palette and patterns.

Why procedural: the paper randomises floor and wall textures each episode so that a vision policy cannot latch
onto one appearance; generating them (rather than shipping image files) gives unlimited variety, costs nothing on
disk, and is reproducible from a seed. Each texture is one of several pattern families (``PATTERNS``) with random
scale, orientation and two to three colours, plus mild per-pixel grain so that even "solid" is not flat.
"""

from __future__ import annotations

import colorsys

import numpy as np

from wildwalk.sim.locations import PATTERNS, Palette


def random_colour(rng: np.random.Generator, palette: Palette) -> np.ndarray:
    """One RGB colour in [0, 1] drawn uniformly from the palette's HSV box."""
    h = rng.uniform(*palette.hue) % 1.0
    s = rng.uniform(*palette.saturation)
    v = rng.uniform(*palette.value)
    return np.array(colorsys.hsv_to_rgb(h, s, v))


def _mask(pattern: str, rng: np.random.Generator, size: int) -> np.ndarray:
    """A (size, size) float field in [0, 1] that selects between the colours; tiles seamlessly."""
    u, v = np.meshgrid(np.arange(size) / size, np.arange(size) / size, indexing="xy")
    n = int(rng.integers(2, 12))  # periods per texture (an integer so the texture tiles)
    if pattern == "solid":
        return np.zeros((size, size))
    if pattern == "checker":
        return ((np.floor(u * n) + np.floor(v * n)) % 2).astype(float)
    if pattern == "stripes":
        w = rng.uniform(0.2, 0.8)
        return (((v if rng.uniform() < 0.5 else u) * n) % 1.0 < w).astype(float)
    if pattern == "diagonal":
        sign = 1 if rng.uniform() < 0.5 else -1
        return (((u + sign * v) * n) % 1.0 < rng.uniform(0.2, 0.8)).astype(float)
    if pattern == "grid":
        w = rng.uniform(0.05, 0.2)
        return (((u * n) % 1.0 < w) | ((v * n) % 1.0 < w)).astype(float)
    if pattern == "dots":
        r = rng.uniform(0.15, 0.4)
        return ((((u * n) % 1.0 - 0.5) ** 2 + ((v * n) % 1.0 - 0.5) ** 2) < r * r).astype(float)
    if pattern == "noise":  # smooth value noise: a small random grid, bilinearly upsampled, periodic
        k = int(rng.integers(4, 24))
        grid = rng.uniform(size=(k, k))
        x, y = u * k, v * k
        x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
        fx, fy = x - x0, y - y0
        fx, fy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
        g = lambda i, j: grid[j % k, i % k]  # noqa: E731
        top = g(x0, y0) * (1 - fx) + g(x0 + 1, y0) * fx
        bottom = g(x0, y0 + 1) * (1 - fx) + g(x0 + 1, y0 + 1) * fx
        return top * (1 - fy) + bottom * fy
    if pattern == "gradient":
        return 0.5 - 0.5 * np.cos(2 * np.pi * (u if rng.uniform() < 0.5 else v))
    if pattern == "tiles":  # bricks / planks: offset rows with dark joints
        rows, cols = n, max(1, n // 2)
        row = np.floor(v * rows)
        shifted = (u * cols + 0.5 * (row % 2)) % 1.0
        joint = 0.06
        return (((v * rows) % 1.0 < joint) | (shifted < joint / 2)).astype(float)
    if pattern == "plaid":
        return 0.5 * ((u * n) % 1.0 < 0.35) + 0.5 * ((v * n) % 1.0 < 0.35)
    if pattern == "rings":
        d = np.sqrt((u - 0.5) ** 2 + (v - 0.5) ** 2)
        return ((d * n * 1.5) % 1.0 < 0.5).astype(float)
    raise ValueError(f"unknown pattern {pattern!r}; known: {PATTERNS}")


def draw_texture(
    rng: np.random.Generator, size: int, palette: Palette, patterns: tuple[str, ...] = PATTERNS
) -> tuple[np.ndarray, str]:
    """A (size, size, 3) uint8 texture and the name of its pattern."""
    pattern = str(rng.choice(patterns))
    mask = _mask(pattern, rng, size)[..., None]
    c1, c2 = random_colour(rng, palette), random_colour(rng, palette)
    image = c1 * (1 - mask) + c2 * mask
    grain = rng.uniform(0.0, 0.06)
    image = image * (1 + grain * rng.standard_normal((size, size, 1)))
    return (np.clip(image, 0, 1) * 255).astype(np.uint8), pattern


def solid_texture(size: int, rgb: tuple[float, float, float]) -> np.ndarray:
    return np.broadcast_to((np.array(rgb) * 255).astype(np.uint8), (size, size, 3)).copy()
