"""From a camera message's pixels to the agent's 64×64 RGB frame: centre square crop, then area averaging.

Why a centre square crop: the simulated egocentric camera is square with a 43.3° field of view, which is the
Logitech C920's *vertical* field of view; the C920's 16:9 frame (1280×720 from ``usb_cam_node``) cropped to its
central 720×720 therefore sees the same 43.3° × 43.3° as the simulated camera, so the real and simulated images
show the world at the same scale. Area averaging (each output pixel the mean of the input pixels it covers) is
what the renderer's own downsampling approximates and, unlike picking pixels, does not alias the floor texture.
"""

from __future__ import annotations

import numpy as np

# ROS sensor_msgs/Image encodings we understand -> (channels, index of R, G, B) ; mono is replicated.
_ENCODINGS: dict[str, tuple[int, tuple[int, int, int]]] = {
    "rgb8": (3, (0, 1, 2)),
    "bgr8": (3, (2, 1, 0)),
    "rgba8": (4, (0, 1, 2)),
    "bgra8": (4, (2, 1, 0)),
    "mono8": (1, (0, 0, 0)),
}
ENCODINGS = tuple(_ENCODINGS)


def decode(data: bytes, width: int, height: int, encoding: str, step: int | None = None) -> np.ndarray:
    """The message's pixels as an (height, width, 3) uint8 RGB array (a view where possible)."""
    if encoding not in _ENCODINGS:
        raise ValueError(f"unsupported image encoding {encoding!r}; supported: {', '.join(ENCODINGS)}")
    channels, rgb = _ENCODINGS[encoding]
    step = width * channels if not step else int(step)
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size < step * height or step < width * channels:
        raise ValueError(f"image data has {buf.size} bytes, need {step} × {height} for {width}×{height} {encoding}")
    rows = buf[: step * height].reshape(height, step)[:, : width * channels]
    pixels = rows.reshape(height, width, channels)
    return pixels[:, :, list(rgb)]


def centre_square(image: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    side = min(h, w)
    top, left = (h - side) // 2, (w - side) // 2
    return image[top : top + side, left : left + side]


def area_resize(image: np.ndarray, size: int) -> np.ndarray:
    """(n, n, 3) -> (size, size, 3) uint8 by averaging the input pixels over each output pixel's area
    (nearest-row/column repetition when upscaling)."""
    n = image.shape[0]
    if n == size:
        return np.ascontiguousarray(image, dtype=np.uint8)
    if n < size:
        idx = (np.arange(size) * n) // size
        return np.ascontiguousarray(image[idx][:, idx], dtype=np.uint8)
    edges = (np.arange(size) * n) // size
    counts = np.diff(np.append(edges, n))
    summed = np.add.reduceat(np.add.reduceat(image.astype(np.uint32), edges, axis=0), edges, axis=1)
    mean = summed / (counts[:, None, None] * counts[None, :, None])
    return np.clip(np.rint(mean), 0, 255).astype(np.uint8)


def to_agent_image(data: bytes, width: int, height: int, encoding: str, step: int | None = None,
                   size: int = 64) -> np.ndarray:
    """A camera message's pixels as the agent sees them: (size, size, 3) uint8 RGB."""
    return area_resize(centre_square(decode(data, width, height, encoding, step)), size)
