"""The LinkerHand-class hand's numbers (``linker.py`` builds the hand from them): contact and appearance
settings, palm and pad geometry, joint servos, finger links and the "cup" pose.

Hand frame (the root body's frame): fingers point along +z, the palm faces -y, the thumb is on the +x side.
Units: metres, kilograms, radians, N*m (joint torques), N*m/rad (servo gains), N*m*s/rad (damping).
"""
from __future__ import annotations

from dataclasses import dataclass

DIP_PER_PIP = 0.75          # coupled DIP angle per PIP angle in linker16 (human-like ~2/3..3/4)

# --- contact / appearance ----------------------------------------------------------------------
HAND_CONTYPE = 1            # hand collides with objects (conaffinity 1) and the floor ...
HAND_CONAFFINITY = 0        # ... but never with itself (except the explicit pinch pairs below)
VISIBLE_GROUP = 2
SITE_GROUP = 3
SLIDING_FRICTION = 1.0
GEOM_FRICTION = (SLIDING_FRICTION, 0.01, 0.0001)          # sliding, torsional (m), rolling (m)
PAIR_FRICTION = (SLIDING_FRICTION, SLIDING_FRICTION, 0.01, 0.0001, 0.0001)
PALM_RGBA = (0.22, 0.22, 0.25, 1.0)
LINK_RGBA = (0.75, 0.75, 0.78, 1.0)
TIP_RGBA = (0.30, 0.30, 0.33, 1.0)

# --- palm geometry (palm body frame: origin at the wrist-side edge of the palm, mid-thickness) -----
WRIST_HALF_SIZE = (0.030, 0.012, 0.015)   # wrist block half extents (m); root body, z 0..0.03
WRIST_MASS = 0.15                          # kg
PALM_HALF_SIZE = (0.045, 0.0125, 0.050)   # 9 cm wide (x), 2.5 cm thick (y), 10 cm long (z)
PALM_MASS = 0.40                           # kg
PAD_MASS = 0.02                            # kg per palm pad
PALM_OFFSET_IN_ROOT = (0.0, 0.0, 2 * WRIST_HALF_SIZE[2])   # palm body origin in the root frame (m)
PALM_SITE_POS = (0.0, -PALM_HALF_SIZE[1], PALM_HALF_SIZE[2])  # centre of the palm surface (m)
# Soft-tissue pads around the hollow of the palm: capsules lying in the palm, rising `height` above
# the palm surface. The thenar (thumb side), the taller hypothenar (little side, it stops objects
# the thumb deflects) and the heel (wrist side) make a shallow cradle, so an object dropped on the
# palm settles instead of rolling off the flat box.


@dataclass(frozen=True)
class PalmPad:
    """A capsule pad from (x, z) `start` to `end` in the palm body frame (m)."""

    start: tuple[float, float]
    end: tuple[float, float]
    radius: float   # m
    height: float   # m above the palm surface

    def fromto(self) -> list[float]:
        axis_y = -PALM_HALF_SIZE[1] + self.radius - self.height
        return [self.start[0], axis_y, self.start[1], self.end[0], axis_y, self.end[1]]


PALM_PADS = {
    "thenar": PalmPad(start=(0.032, 0.012), end=(0.028, 0.060), radius=0.012, height=0.006),
    "hypothenar": PalmPad(start=(-0.034, 0.012), end=(-0.034, 0.065), radius=0.011, height=0.010),
    "heel": PalmPad(start=(-0.026, 0.010), end=(0.022, 0.010), radius=0.010, height=0.006),
}


@dataclass(frozen=True)
class ServoJoint:
    """One hinge joint and the position servo that drives it (when it is actuated)."""

    lower: float        # rad
    upper: float        # rad
    kp: float           # servo stiffness, N*m/rad
    kv: float           # servo velocity gain, N*m*s/rad
    max_torque: float   # |actuator force| limit, N*m
    damping: float      # passive joint damping, N*m*s/rad
    armature: float     # reflected rotor inertia, kg*m^2


# Damping (joint damping + servo kv) is at least critical for the joint's armature and caps the
# free-swing speed at about max_torque / (damping + kv) ~ 10 rad/s: a full close in ~0.2 s.
MCP_ABDUCTION = ServoJoint(-0.30, 0.30, kp=5.0, kv=0.08, max_torque=1.5, damping=0.15, armature=0.002)
MCP_FLEXION = ServoJoint(0.0, 1.57, kp=10.0, kv=0.10, max_torque=4.0, damping=0.30, armature=0.003)
PIP_FLEXION = ServoJoint(0.0, 1.60, kp=6.0, kv=0.06, max_torque=2.5, damping=0.20, armature=0.002)
DIP_FLEXION = ServoJoint(0.0, 1.20, kp=3.0, kv=0.03, max_torque=1.2, damping=0.10, armature=0.001)
THUMB_CMC_ROTATION = ServoJoint(0.0, 1.60, kp=8.0, kv=0.08, max_torque=3.0, damping=0.25, armature=0.003)
THUMB_CMC_ABDUCTION = ServoJoint(0.0, 1.20, kp=8.0, kv=0.08, max_torque=3.0, damping=0.25, armature=0.003)
THUMB_MCP_FLEXION = ServoJoint(0.0, 1.20, kp=6.0, kv=0.06, max_torque=2.5, damping=0.20, armature=0.002)
THUMB_IP_FLEXION = ServoJoint(0.0, 1.40, kp=3.0, kv=0.03, max_torque=1.2, damping=0.10, armature=0.001)

FLEXION_AXIS = (1.0, 0.0, 0.0)    # +x: curls a finger's +z toward the palm side (-y)
ABDUCTION_AXIS = (0.0, 1.0, 0.0)  # +y: swings a finger toward the thumb side (+x)


@dataclass(frozen=True)
class Phalanx:
    """One finger link: a capsule along the link's +z, starting at its joint."""

    length: float   # joint-to-next-joint (or joint-to-tip for the distal link), m
    radius: float   # capsule radius, m
    mass: float     # kg


@dataclass(frozen=True)
class LongFinger:
    """Index, middle, ring or little finger."""

    name: str
    mcp_pos: tuple[float, float, float]     # MCP joint centre in the palm body frame, m
    proximal: Phalanx
    middle: Phalanx
    distal: Phalanx


LONG_FINGERS = (  # thumb side (+x) to little side (-x), 19 mm pitch
    LongFinger("index", (0.0285, 0.0, 0.097),
               Phalanx(0.040, 0.0090, 0.035), Phalanx(0.025, 0.0085, 0.020), Phalanx(0.021, 0.0080, 0.013)),
    LongFinger("middle", (0.0095, 0.0, 0.100),
               Phalanx(0.042, 0.0090, 0.037), Phalanx(0.027, 0.0085, 0.022), Phalanx(0.021, 0.0080, 0.014)),
    LongFinger("ring", (-0.0095, 0.0, 0.097),
               Phalanx(0.040, 0.0090, 0.035), Phalanx(0.025, 0.0085, 0.020), Phalanx(0.021, 0.0080, 0.013)),
    LongFinger("little", (-0.0285, 0.0, 0.090),
               Phalanx(0.033, 0.0085, 0.028), Phalanx(0.020, 0.0080, 0.016), Phalanx(0.019, 0.0075, 0.011)),
)

# Thumb: the metacarpal sits in the thenar region, palm side, and is tilted toward +x at rest.
THUMB_CMC_POS = (0.034, -0.012, 0.014)      # CMC joint centre in the palm body frame, m
THUMB_REST_TILT = 0.35                       # rad about +y: rest direction between +z and +x
THUMB_METACARPAL = Phalanx(0.045, 0.0110, 0.050)
THUMB_PROXIMAL = Phalanx(0.032, 0.0095, 0.030)
THUMB_DISTAL = Phalanx(0.028, 0.0085, 0.020)

PINCH_PAIRS = (("thumb", "index"), ("thumb", "middle"))   # distal-distal explicit contact pairs

# Half-curled "cup" in joint angles (rad); converted to normalised actuator targets per variant.
CUP_ANGLES = {
    "mcp_abd": 0.0, "mcp_flex": 0.45, "pip": 0.55, "dip": 0.40,
    "thumb_cmc_rot": 0.40, "thumb_cmc_abd": 0.60, "thumb_mcp": 0.25, "thumb_ip": 0.25,
}
