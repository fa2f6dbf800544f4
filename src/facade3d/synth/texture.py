"""Procedural materials evaluated at texture coordinates (metres).

Each material maps ``uv`` (n, 2) metres and the patch ``size`` (n, 2) to a
linear-RGB albedo (n, 3) in [0, 1] and a bump slope (n, 2) (height gradient
along u and v) that perturbs the shading normal. Noise is a seeded lattice
hash, so the same seed gives the same texture on every machine.
"""

from __future__ import annotations

import numpy as np

_M1 = np.uint64(0x9E3779B97F4A7C15)
_M2 = np.uint64(0xBF58476D1CE4E5B9)
_M3 = np.uint64(0x94D049BB133111EB)


def hash01(*keys: np.ndarray, seed: int = 0) -> np.ndarray:
    """Deterministic pseudo-random values in [0, 1) from integer keys (splitmix64)."""
    with np.errstate(over="ignore"):
        h = np.full(np.broadcast(*keys).shape, np.uint64(seed) * _M1 + np.uint64(1), dtype=np.uint64)
        for key in keys:
            h ^= np.asarray(key).astype(np.int64).astype(np.uint64) + _M1 + (h << np.uint64(6)) + (h >> np.uint64(2))
            h = (h ^ (h >> np.uint64(30))) * _M2
            h = (h ^ (h >> np.uint64(27))) * _M3
            h ^= h >> np.uint64(31)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def value_noise(uv: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """Smooth lattice noise in [0, 1) with features of ``scale`` metres."""
    p = np.asarray(uv, dtype=np.float64) / scale
    i = np.floor(p)
    f = p - i
    f = f * f * (3.0 - 2.0 * f)
    i0, i1 = i[:, 0], i[:, 1]
    a = hash01(i0, i1, seed=seed)
    b = hash01(i0 + 1, i1, seed=seed)
    c = hash01(i0, i1 + 1, seed=seed)
    d = hash01(i0 + 1, i1 + 1, seed=seed)
    return (a * (1 - f[:, 0]) + b * f[:, 0]) * (1 - f[:, 1]) + (c * (1 - f[:, 0]) + d * f[:, 0]) * f[:, 1]


def fbm(uv: np.ndarray, scale: float, seed: int, octaves: int = 4) -> np.ndarray:
    """Fractal sum of value noise, in [0, 1)."""
    total = np.zeros(len(uv))
    weight = 0.5
    norm = 0.0
    for k in range(octaves):
        total += weight * value_noise(uv, scale / 2**k, seed + 7919 * k)
        norm += weight
        weight *= 0.5
    return total / norm


def _slope(height, uv: np.ndarray, eps: float = 0.004) -> np.ndarray:
    """Finite-difference gradient (n, 2) of a height function of uv."""
    du = np.array([eps, 0.0])
    dv = np.array([0.0, eps])
    return np.column_stack([(height(uv + du) - height(uv - du)), (height(uv + dv) - height(uv - dv))]) / (2 * eps)


def stone(uv: np.ndarray, size: np.ndarray, seed: int, tint=(0.62, 0.54, 0.42)) -> tuple[np.ndarray, np.ndarray]:
    """Rough ashlar masonry: courses of irregular blocks, mortar joints, pitted rock."""
    course = 0.34
    row = np.floor(uv[:, 1] / course)
    length = 0.45 + 0.35 * hash01(row, seed=seed + 11)
    shifted = uv[:, 0] + length * hash01(row, seed=seed + 12)
    block = np.floor(shifted / length)
    along = shifted - block * length
    across = uv[:, 1] - row * course
    joint = np.minimum(np.minimum(along, length - along), np.minimum(across, course - across))
    mortar = joint < 0.012
    block_tone = 0.75 + 0.4 * hash01(row, block, seed=seed + 13)
    grain = fbm(uv, 0.08, seed + 14)

    def rock(p):
        return 0.010 * fbm(p, 0.05, seed + 15, octaves=3)

    albedo = np.asarray(tint)[None, :] * (block_tone * (0.7 + 0.5 * grain))[:, None]
    pits = fbm(uv, 0.02, seed + 16, octaves=2) < 0.25
    albedo[pits] *= 0.75
    albedo[mortar] = np.array([0.48, 0.45, 0.40]) * (0.8 + 0.3 * grain[mortar, None])
    slope = _slope(rock, uv)
    slope[mortar] *= 0.3
    return np.clip(albedo, 0, 1), slope


def plaster(uv: np.ndarray, size: np.ndarray, seed: int, tint=(0.80, 0.80, 0.77)) -> tuple[np.ndarray, np.ndarray]:
    """Smooth, uniformly coloured render."""
    tone = 0.97 + 0.06 * fbm(uv, 0.5, seed + 21, octaves=3)
    return np.clip(np.asarray(tint)[None, :] * tone[:, None], 0, 1), np.zeros((len(uv), 2))


def brick(uv: np.ndarray, size: np.ndarray, seed: int, tint=(0.58, 0.27, 0.18)) -> tuple[np.ndarray, np.ndarray]:
    """Brick in running bond: 215 x 65 mm bricks, 10 mm mortar joints, brick-to-brick tone."""
    course, length = 0.075, 0.225
    row = np.floor(uv[:, 1] / course)
    shifted = uv[:, 0] + 0.5 * length * (row % 2)
    block = np.floor(shifted / length)
    along, across = shifted - block * length, uv[:, 1] - row * course
    mortar = (np.minimum(along, length - along) < 0.005) | (np.minimum(across, course - across) < 0.005)
    tone = 0.75 + 0.45 * hash01(row, block, seed=seed + 61)
    albedo = np.asarray(tint)[None, :] * (tone * (0.85 + 0.3 * fbm(uv, 0.05, seed + 62, octaves=2)))[:, None]
    albedo[mortar] = np.array([0.62, 0.60, 0.55])
    slope = np.zeros((len(uv), 2))
    slope[mortar] = 0.4 * np.sign(np.column_stack([along - length / 2, across - course / 2]))[mortar]
    return np.clip(albedo, 0, 1), slope


def timber(uv: np.ndarray, size: np.ndarray, seed: int, tint=(0.50, 0.36, 0.22)) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal weatherboard cladding: 150 mm boards with shadow lines and grain."""
    board = np.floor(uv[:, 1] / 0.15)
    within = uv[:, 1] - board * 0.15
    grain = fbm(np.column_stack([uv[:, 0] * 0.5, uv[:, 1] * 10.0]), 1.0, seed + 71)
    tone = (0.8 + 0.3 * hash01(board, seed=seed + 72)) * (0.8 + 0.35 * grain) * (0.75 + 0.25 * np.clip(within / 0.03, 0, 1))
    albedo = np.asarray(tint)[None, :] * tone[:, None]
    slope = np.zeros((len(uv), 2))
    slope[within < 0.02, 1] = -0.5
    return np.clip(albedo, 0, 1), slope


def glass(uv: np.ndarray, size: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Window: painted frame with a mullion and a transom around dark glazing."""
    bar = 0.07
    u, v, w, h = uv[:, 0], uv[:, 1], size[:, 0], size[:, 1]
    on_frame = (u < bar) | (u > w - bar) | (v < bar) | (np.abs(u - w / 2) < bar / 2) | (np.abs(v - 0.62 * h) < bar / 2)
    sky_reflection = 0.10 + 0.10 * (v / np.maximum(h, 1e-6))
    albedo = np.column_stack([sky_reflection * 0.8, sky_reflection * 0.95, sky_reflection * 1.2])
    albedo[on_frame] = np.array([0.55, 0.52, 0.47]) * (0.9 + 0.1 * fbm(uv[on_frame], 0.3, seed + 31))[:, None]
    return np.clip(albedo, 0, 1), np.zeros((len(uv), 2))


def wood(uv: np.ndarray, size: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Door: vertical planks of grained, dark wood."""
    plank = np.floor(uv[:, 0] / 0.18)
    grain = fbm(np.column_stack([uv[:, 0] * 12.0, uv[:, 1] * 0.6]), 1.0, seed + 41)
    tone = (0.75 + 0.3 * hash01(plank, seed=seed + 42)) * (0.7 + 0.5 * grain)
    albedo = np.array([0.32, 0.18, 0.09])[None, :] * tone[:, None]
    gap = (uv[:, 0] - plank * 0.18) < 0.008
    albedo[gap] *= 0.4
    return np.clip(albedo, 0, 1), np.zeros((len(uv), 2))


def interior(uv: np.ndarray, size: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Dim room seen through a hollow opening."""
    tone = 0.8 + 0.4 * fbm(uv, 0.6, seed + 51, octaves=2)
    return np.array([0.07, 0.065, 0.06])[None, :] * tone[:, None], np.zeros((len(uv), 2))


def asphalt(uv: np.ndarray, size: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    tone = 0.75 + 0.5 * fbm(uv, 0.05, seed + 61, octaves=3)
    return np.array([0.16, 0.16, 0.17])[None, :] * tone[:, None], np.zeros((len(uv), 2))


def paving(uv: np.ndarray, size: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Square stone slabs with joints."""
    slab = 0.5
    cell = np.floor(uv / slab)
    local = uv - cell * slab
    joint = (np.minimum(local, slab - local) < 0.01).any(axis=1)
    tone = (0.8 + 0.25 * hash01(cell[:, 0], cell[:, 1], seed=seed + 71)) * (0.85 + 0.3 * fbm(uv, 0.1, seed + 72, 2))
    albedo = np.array([0.50, 0.48, 0.45])[None, :] * tone[:, None]
    albedo[joint] *= 0.5
    return np.clip(albedo, 0, 1), np.zeros((len(uv), 2))


def foliage(uv: np.ndarray, size: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    leaves = fbm(uv, 0.15, seed + 81)
    albedo = np.column_stack([0.06 + 0.10 * leaves, 0.20 + 0.25 * leaves, 0.04 + 0.06 * leaves])

    def height(p):
        return 0.05 * fbm(p, 0.1, seed + 82, 2)

    return albedo, _slope(height, uv)


def paint(uv: np.ndarray, size: np.ndarray, seed: int, tint=(0.55, 0.05, 0.05)) -> tuple[np.ndarray, np.ndarray]:
    return np.tile(np.asarray(tint, dtype=np.float64), (len(uv), 1)), np.zeros((len(uv), 2))


def roof_tiles(uv: np.ndarray, size: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    tone = 0.8 + 0.3 * fbm(uv, 0.3, seed + 91, 2)
    return np.array([0.45, 0.22, 0.14])[None, :] * tone[:, None], np.zeros((len(uv), 2))


MATERIALS = {
    "stone": stone,
    "plaster": plaster,
    "brick": brick,
    "timber": timber,
    "glass": glass,
    "wood": wood,
    "interior": interior,
    "asphalt": asphalt,
    "paving": paving,
    "foliage": foliage,
    "paint": paint,
    "roof": roof_tiles,
}


def material(name: str):
    """The material function ``name``; ``stone``, ``plaster``, ``brick``, ``timber`` and ``paint`` take a tint (``name:r,g,b``)."""
    base, _, tint = name.partition(":")
    if base not in MATERIALS:
        raise ValueError(f"unknown material {base!r}; known: {', '.join(MATERIALS)}")
    function = MATERIALS[base]
    if not tint:
        return function
    rgb = tuple(float(v) for v in tint.split(","))
    return lambda uv, size, seed: function(uv, size, seed, tint=rgb)
