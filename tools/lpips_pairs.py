"""The LPIPS fixture's image pairs, shared by lpips_reference.py.

Every image is 8-bit RGB built with integer arithmetic only, so that the Rust
test (`tests/eval/lpips.rs`) rebuilds exactly the same pixels; keep the
two in step. An image is returned as a uint8 array of shape (3, H, W)
(planar, like `vcs_slam::Image`).

Pair spec (also written into fixtures/lpips/reference.json):
  a: {"pattern": [w, h, seed]} or {"png": "<file in fixtures/lpips>"}
  b: one op applied to a:
     "same" | "noise:<amp>:<seed>" | "blur" | "shift:<dx>:<dy>" |
     "bright:<delta>" | "pattern:<seed>" | "png:<file>"
"""

import numpy as np

M32 = np.uint64(0xFFFFFFFF)


def pattern(w, h, seed):
    """Ramps, 3-level blocks and a radial term, mod 256 (int64 throughout)."""
    c, y, x = np.meshgrid(np.arange(3), np.arange(h), np.arange(w), indexing="ij")
    c, y, x = c.astype(np.int64), y.astype(np.int64), x.astype(np.int64)
    cx, cy = w // 2, h // 2
    r2 = (x - cx) ** 2 + (y - cy) ** 2
    v = (x * (c + 1) * 7 + y * (3 - c) * 5) // 4
    v = v + ((x // 23 + y // 17 + c + seed) % 3) * 60
    v = v + r2 // (64 + 32 * c)
    return (v % 256).astype(np.uint8)


def hash3(x, y, c, seed):
    """32-bit integer hash of (x, y, c, seed), wrapping arithmetic."""
    m = lambda a, b: (a * np.uint64(b)) & M32
    h = m(x, 73856093) ^ m(y, 19349663) ^ m(c * np.uint64(3) + np.uint64(seed), 83492791)
    h = h ^ (h >> np.uint64(13))
    h = m(h, 0x5BD1E995)
    h = h ^ (h >> np.uint64(15))
    return h


def noise(img, amp, seed):
    """Adds an integer in [-amp, amp] per value, clamped to [0, 255]."""
    _, h, w = img.shape
    c, y, x = np.meshgrid(np.arange(3), np.arange(h), np.arange(w), indexing="ij")
    hv = hash3(x.astype(np.uint64), y.astype(np.uint64), c.astype(np.uint64), seed)
    n = (hv % np.uint64(2 * amp + 1)).astype(np.int64) - amp
    return np.clip(img.astype(np.int64) + n, 0, 255).astype(np.uint8)


def blur(img):
    """3x3 box filter, edge-replicated, rounded: (sum + 4) // 9."""
    p = np.pad(img.astype(np.int64), ((0, 0), (1, 1), (1, 1)), mode="edge")
    _, h, w = img.shape
    s = sum(p[:, dy : dy + h, dx : dx + w] for dy in range(3) for dx in range(3))
    return ((s + 4) // 9).astype(np.uint8)


def shift(img, dx, dy):
    """out(x, y) = img(min(x + dx, w - 1), min(y + dy, h - 1))."""
    _, h, w = img.shape
    xs = np.minimum(np.arange(w) + dx, w - 1)
    ys = np.minimum(np.arange(h) + dy, h - 1)
    return img[:, ys][:, :, xs]


def bright(img, d):
    return np.clip(img.astype(np.int64) + d, 0, 255).astype(np.uint8)


def read_png(path):
    from PIL import Image

    a = np.asarray(Image.open(path).convert("RGB"))
    return np.ascontiguousarray(a.transpose(2, 0, 1))


# render_room0_000009.png: the colour render of eval frame 9 written by
# `vcs-slam run --frames 10` (default config, commit b73c208); its GT,
# gt_room0_000009.png, is frame 9 of the default scene (`data/room0/results/
# frame000009.png` from configs/synth/room0.toml).
PAIRS = [
    ("identical_320x240", {"pattern": [320, 240, 0]}, "same"),
    ("noise8_320x240", {"pattern": [320, 240, 0]}, "noise:8:1"),
    ("noise40_320x240", {"pattern": [320, 240, 0]}, "noise:40:2"),
    ("blur_320x240", {"pattern": [320, 240, 0]}, "blur"),
    ("shift2x1_320x240", {"pattern": [320, 240, 0]}, "shift:2:1"),
    ("bright24_320x240", {"pattern": [320, 240, 0]}, "bright:24"),
    ("render_vs_gt_320x240", {"png": "render_room0_000009.png"}, "png:gt_room0_000009.png"),
    ("noise16_240x320", {"pattern": [240, 320, 3]}, "noise:16:3"),
    ("pattern0_vs_1_640x480", {"pattern": [640, 480, 0]}, "pattern:1"),
    ("noise16_1200x680", {"pattern": [1200, 680, 0]}, "noise:16:4"),
    ("blur_1200x680", {"pattern": [1200, 680, 0]}, "blur"),
    ("shift3x0_1200x680", {"pattern": [1200, 680, 2]}, "shift:3:0"),
    ("noise16_97x61", {"pattern": [97, 61, 5]}, "noise:16:5"),
    ("blur_31x31", {"pattern": [31, 31, 6]}, "blur"),
]


def build(a_spec, b_op, folder):
    if "pattern" in a_spec:
        a = pattern(*a_spec["pattern"])
    else:
        a = read_png(f"{folder}/{a_spec['png']}")
    kind, *args = b_op.split(":")
    if kind == "same":
        b = a.copy()
    elif kind == "noise":
        b = noise(a, int(args[0]), int(args[1]))
    elif kind == "blur":
        b = blur(a)
    elif kind == "shift":
        b = shift(a, int(args[0]), int(args[1]))
    elif kind == "bright":
        b = bright(a, int(args[0]))
    elif kind == "pattern":
        _, h, w = a.shape
        b = pattern(w, h, int(args[0]))
    elif kind == "png":
        b = read_png(f"{folder}/{args[0]}")
    else:
        raise ValueError(b_op)
    return a, b
