"""The built-in objects: Tele-Catch's 10 training and 3 unseen categories as primitive compounds.

Each builder is pure code (no files, no randomness) and returns a fresh ``ObjectModel``. Sizes are
plausible real ones (5-20 cm largest extent, in metres), masses in kg. Objects with a natural
upright pose stand along +z.
"""
from __future__ import annotations

import math

from .base import ObjectModel, Part
from .shapes import about_axis, box, capsule_between, cylinder, ellipsoid, sphere

Y_AXIS = (0.0, 1.0, 0.0)
Z_AXIS = (0.0, 0.0, 1.0)
BLACK = (0.08, 0.08, 0.08, 1.0)


def _make(name, label, split, parts, mass, task=None) -> ObjectModel:
    return ObjectModel(name=name, label=label, split=split, parts=tuple(parts), mass=mass,
                       task=task or f"catch the falling {label}")


def ball() -> ObjectModel:
    """Tennis-ball-sized sphere, 7 cm, 60 g."""
    return _make("ball", "ball", "train", [sphere(0.035, (0, 0, 0), (0.85, 0.95, 0.20, 1))], 0.06)


def bear() -> ObjectModel:
    """Teddy bear, ~17 cm tall: body, head, snout, two ears, two arms, two legs; 150 g."""
    fur, dark = (0.60, 0.40, 0.22, 1), (0.40, 0.25, 0.12, 1)
    parts = [
        ellipsoid((0.032, 0.030, 0.042), (0, 0, 0), fur),
        sphere(0.028, (0, 0, 0.066), fur),
        sphere(0.011, (0.025, 0, 0.060), dark),
    ]
    for side in (1, -1):
        parts.append(sphere(0.011, (0, side * 0.021, 0.090), dark))
        parts.append(capsule_between((0.005, side * 0.028, 0.018),
                                     (0.018, side * 0.048, -0.008), 0.011, fur))
        parts.append(capsule_between((0.008, side * 0.018, -0.036),
                                     (0.034, side * 0.022, -0.048), 0.013, fur))
    return _make("bear", "teddy bear", "train", parts, 0.15)


def cookie() -> ObjectModel:
    """Flat round cookie, 8 cm diameter, 1 cm thick, 25 g."""
    return _make("cookie", "cookie", "train",
                 [cylinder(0.040, 0.005, (0, 0, 0), (0.82, 0.60, 0.32, 1))], 0.025)


def _ring_wall(radius: float, thickness: float, half_height: float, z: float, rgba,
               count: int = 12) -> list[Part]:
    """A cylindrical open wall made of ``count`` thin boxes (outer radius ``radius``, m)."""
    mid = radius - thickness / 2.0
    half_width = mid * math.tan(math.pi / count) + thickness / 2.0
    parts = []
    for k in range(count):
        angle = 2.0 * math.pi * k / count
        parts.append(box((thickness / 2.0, half_width, half_height),
                         (mid * math.cos(angle), mid * math.sin(angle), z), rgba,
                         about_axis(Z_AXIS, angle)))
    return parts


def cup() -> ObjectModel:
    """Open mug: 8 cm wide, 9 cm tall ring of 12 wall boxes, a base disc and a handle; 250 g."""
    glaze = (0.20, 0.45, 0.85, 1)
    parts = _ring_wall(0.040, 0.004, 0.045, 0.0, glaze)
    parts.append(cylinder(0.040, 0.003, (0, 0, -0.042), glaze))
    parts.append(capsule_between((0.058, 0, -0.018), (0.058, 0, 0.018), 0.005, glaze))
    parts.append(capsule_between((0.039, 0, 0.025), (0.058, 0, 0.018), 0.005, glaze))
    parts.append(capsule_between((0.039, 0, -0.025), (0.058, 0, -0.018), 0.005, glaze))
    return _make("cup", "cup", "train", parts, 0.25)


def fish() -> ObjectModel:
    """Toy fish lying on its side (z lateral): flattened body with flat flanks, forked tail and a
    dorsal fin; 15 cm, 100 g."""
    scales, fins = (0.95, 0.50, 0.10, 1), (0.90, 0.30, 0.05, 1)
    parts = [
        ellipsoid((0.060, 0.030, 0.014), (0, 0, 0), scales),
        cylinder(0.018, 0.014, (0, 0, 0), scales),  # flat flanks: it rests instead of rocking
    ]
    for side in (1, -1):
        parts.append(box((0.020, 0.008, 0.003), (-0.072, side * 0.012, 0), fins,
                         about_axis(Z_AXIS, side * 0.6)))
    parts.append(box((0.018, 0.010, 0.002), (-0.005, 0.032, 0), fins))
    return _make("fish", "fish", "train", parts, 0.10)


def ipod() -> ObjectModel:
    """Classic music player: 10.4 x 6.2 x 1.3 cm slab with a click wheel; 120 g."""
    parts = [
        box((0.031, 0.052, 0.0065), (0, 0, 0), (0.92, 0.92, 0.95, 1)),
        cylinder(0.019, 0.0006, (0, -0.022, 0.0068), (0.55, 0.55, 0.60, 1)),
        box((0.025, 0.019, 0.0006), (0, 0.026, 0.0068), (0.05, 0.10, 0.20, 1)),
    ]
    return _make("ipod", "ipod", "train", parts, 0.12)


def showerhead() -> ObjectModel:
    """Hand shower: 8 cm disc head, a nozzle plate, a neck and a 10 cm straight handle in the
    head's mid-plane; 20 cm long, 250 g."""
    chrome, plate = (0.75, 0.78, 0.82, 1), (0.35, 0.38, 0.42, 1)
    parts = [
        cylinder(0.040, 0.012, (0, 0, 0), chrome),
        cylinder(0.034, 0.002, (0, 0, 0.013), plate),
        sphere(0.0115, (-0.042, 0, 0), chrome),
        capsule_between((-0.046, 0, 0), (-0.146, 0, 0), 0.011, chrome),
    ]
    return _make("showerhead", "showerhead", "train", parts, 0.25)


def teapot() -> ObjectModel:
    """Teapot: 11 cm body on a flat foot, lid and knob, a spout and a loop handle; 350 g."""
    porcelain, accent = (0.95, 0.93, 0.88, 1), (0.70, 0.15, 0.20, 1)
    parts = [
        ellipsoid((0.055, 0.055, 0.042), (0, 0, 0), porcelain),
        cylinder(0.034, 0.004, (0, 0, -0.040), porcelain),
        cylinder(0.030, 0.004, (0, 0, 0.042), accent),
        sphere(0.009, (0, 0, 0.053), accent),
        capsule_between((0.045, 0, -0.005), (0.088, 0, 0.032), 0.008, porcelain),
        capsule_between((-0.082, 0, -0.014), (-0.082, 0, 0.022), 0.006, porcelain),
        capsule_between((-0.050, 0, 0.024), (-0.082, 0, 0.022), 0.006, porcelain),
        capsule_between((-0.050, 0, -0.016), (-0.082, 0, -0.014), 0.006, porcelain),
    ]
    return _make("teapot", "teapot", "train", parts, 0.35)


def truck() -> ObjectModel:
    """Toy pickup truck: chassis, cab, open bed walls and 4 wheels; 15 x 8 cm, 200 g."""
    paint, bed = (0.85, 0.12, 0.10, 1), (0.55, 0.08, 0.08, 1)
    parts = [
        box((0.075, 0.030, 0.006), (0, 0, -0.012), bed),
        box((0.025, 0.030, 0.022), (0.048, 0, 0.016), paint),
        box((0.048, 0.003, 0.010), (-0.027, 0.027, 0.004), paint),
        box((0.048, 0.003, 0.010), (-0.027, -0.027, 0.004), paint),
        box((0.003, 0.030, 0.010), (-0.072, 0, 0.004), paint),
    ]
    for x in (0.045, -0.045):
        for y in (0.034, -0.034):
            parts.append(cylinder(0.016, 0.006, (x, y, -0.022), BLACK, axis=Y_AXIS))
    return _make("truck", "toy truck", "train", parts, 0.20)


def vase() -> ObjectModel:
    """Vase: foot, bulbous body, neck and lip stacked along z; 15 cm tall, 400 g."""
    clay, rim = (0.30, 0.65, 0.55, 1), (0.18, 0.45, 0.38, 1)
    parts = [
        cylinder(0.030, 0.008, (0, 0, -0.060), rim),
        ellipsoid((0.045, 0.045, 0.050), (0, 0, -0.020), clay),
        cylinder(0.018, 0.025, (0, 0, 0.045), clay),
        cylinder(0.026, 0.005, (0, 0, 0.072), rim),
    ]
    return _make("vase", "vase", "train", parts, 0.40)


def eraser() -> ObjectModel:
    """Block eraser with a paper sleeve: 6 x 2.2 x 1.2 cm, 20 g."""
    parts = [
        box((0.030, 0.011, 0.006), (0, 0, 0), (0.97, 0.75, 0.80, 1)),
        box((0.017, 0.0115, 0.0065), (0.010, 0, 0), (0.15, 0.30, 0.75, 1)),
    ]
    return _make("eraser", "eraser", "unseen", parts, 0.02)


def telephone() -> ObjectModel:
    """Telephone handset: a curved-down earpiece and mouthpiece on a grip; 19 cm, 200 g."""
    plastic = (0.25, 0.25, 0.30, 1)
    parts = [capsule_between((-0.055, 0, 0), (0.055, 0, 0), 0.013, plastic)]
    for side in (1, -1):
        parts.append(box((0.022, 0.024, 0.012), (side * 0.072, 0, -0.012), plastic,
                         about_axis(Y_AXIS, side * 0.35)))
    return _make("telephone", "telephone", "unseen", parts, 0.20)


def bottle() -> ObjectModel:
    """Plastic drink bottle: body, shoulder, neck and cap; 6.6 cm wide, 18 cm tall, 300 g."""
    plastic, cap = (0.55, 0.85, 0.95, 0.9), (0.10, 0.55, 0.20, 1)
    parts = [
        cylinder(0.033, 0.062, (0, 0, 0), plastic),
        ellipsoid((0.033, 0.033, 0.022), (0, 0, 0.062), plastic),
        cylinder(0.013, 0.014, (0, 0, 0.092), plastic),
        cylinder(0.015, 0.008, (0, 0, 0.110), cap),
    ]
    return _make("bottle", "bottle", "unseen", parts, 0.30)


TRAIN_BUILDERS = (ball, bear, cookie, cup, fish, ipod, showerhead, teapot, truck, vase)
UNSEEN_BUILDERS = (eraser, telephone, bottle)
BUILDERS = {builder.__name__: builder for builder in TRAIN_BUILDERS + UNSEEN_BUILDERS}
