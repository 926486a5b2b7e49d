"""Named locations (where a simulated robot lives) and evaluation contexts (what is changed at test time).

Why locations: the paper's two robots learned in two different places — different court sizes, floors, walls,
furniture around the court and daylight — and shared their data. A location fixes those traits; per episode the
textures and lighting are still drawn afresh within the location's style, so each location is a distribution of
appearances, not one picture.

Why contexts: the paper evaluates a trained policy under conditions it was not trained in: an extra wall inside
the court (Figure 3), a black floor, and a third robot of the same model (Table 2). A context is applied on top
of any location.
"""

from __future__ import annotations

import dataclasses

from wildwalk.errors import ConfigError
from wildwalk.robot.base import JOINT_NAMES

# Where and under which conditions a robot runs when nothing says otherwise: the training court, as trained.
DEFAULT_LOCATION = "lab"
DEFAULT_CONTEXT = "nominal"

PATTERNS = ("solid", "checker", "stripes", "diagonal", "grid", "dots", "noise", "gradient", "tiles", "plaid", "rings")


@dataclasses.dataclass(frozen=True)
class Palette:
    """Where colours are drawn from, in HSV (each an interval in [0, 1]; hue wraps)."""

    hue: tuple[float, float] = (0.0, 1.0)
    saturation: tuple[float, float] = (0.1, 0.9)
    value: tuple[float, float] = (0.2, 0.95)


@dataclasses.dataclass(frozen=True)
class Location:
    """A place: court geometry, the style textures are drawn in, the room around the court, and the light."""

    name: str
    court_size: tuple[float, float]  # inner size x, y in metres
    wall_height: float = 0.40
    floor: Palette = Palette()
    wall: Palette = Palette()
    patterns: tuple[str, ...] = PATTERNS
    room_rgb: tuple[float, float, float] = (0.5, 0.5, 0.5)  # the room beyond the court walls (seen over them)
    room_margin: float = 1.5  # metres from the court walls to the room walls
    light_rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    light_intensity: float = 0.6  # diffuse of the main light; jittered ±light_jitter per episode
    ambient: float = 0.35
    light_dir: tuple[float, float, float] = (0.3, 0.2, -1.0)
    light_jitter: float = 0.25  # relative jitter of intensity and direction per episode

    def __post_init__(self) -> None:
        if len(self.court_size) != 2 or min(self.court_size) < 1.5 or max(self.court_size) > 20:
            raise ConfigError("court_size", self.court_size, "two side lengths in metres, each in [1.5, 20]")
        unknown = set(self.patterns) - set(PATTERNS)
        if unknown or not self.patterns:
            raise ConfigError("patterns", self.patterns, f"a non-empty subset of {PATTERNS}")


LOCATIONS: dict[str, Location] = {
    loc.name: loc
    for loc in (
        # The paper's simulated court: 4 x 4 m, anything goes.
        Location("lab", (4.0, 4.0), room_rgb=(0.55, 0.57, 0.6), light_rgb=(0.95, 0.97, 1.0)),
        # A living room: smaller court, warm light, wooden / carpet-like floors, pastel walls.
        Location("home", (3.0, 2.5), wall_height=0.35,
                 floor=Palette(hue=(0.03, 0.12), saturation=(0.3, 0.7), value=(0.25, 0.7)),
                 wall=Palette(hue=(0.0, 1.0), saturation=(0.05, 0.35), value=(0.7, 0.95)),
                 patterns=("solid", "stripes", "noise", "tiles", "plaid", "gradient"),
                 room_rgb=(0.75, 0.68, 0.55), light_rgb=(1.0, 0.88, 0.7), light_intensity=0.5, ambient=0.3),
        # An office: large court, grey-blue carpet tiles, cool fluorescent light from above.
        Location("office", (5.0, 4.0), wall_height=0.45,
                 floor=Palette(hue=(0.55, 0.7), saturation=(0.05, 0.4), value=(0.25, 0.6)),
                 patterns=("solid", "checker", "grid", "noise", "tiles"),
                 room_rgb=(0.8, 0.8, 0.78), light_rgb=(0.9, 0.95, 1.0), light_intensity=0.7, ambient=0.4,
                 light_dir=(0.0, 0.05, -1.0)),
        # A garage: dim, low sun through a door, concrete-like floors.
        Location("garage", (3.5, 3.5), wall_height=0.30,
                 floor=Palette(saturation=(0.0, 0.2), value=(0.2, 0.55)),
                 patterns=("solid", "noise", "grid", "dots", "diagonal"),
                 room_rgb=(0.3, 0.3, 0.32), light_rgb=(1.0, 0.92, 0.8), light_intensity=0.45, ambient=0.2,
                 light_dir=(0.8, 0.3, -0.5), light_jitter=0.35),
        # A sports hall: big court, saturated colours, bright even light.
        Location("gym", (6.0, 6.0), wall_height=0.50,
                 floor=Palette(saturation=(0.4, 1.0), value=(0.4, 0.95)),
                 wall=Palette(saturation=(0.5, 1.0), value=(0.5, 1.0)),
                 room_rgb=(0.85, 0.85, 0.9), light_intensity=0.8, ambient=0.45, light_dir=(0.1, -0.1, -1.0)),
    )
}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class RobotVariant:
    """How one physical robot differs from the model: wear and calibration (scales are relative to the model).

    Bounds are what a used Dynamixel-driven robot plausibly shows: servo friction up to ~2x as gears wear, a bit
    more damping, 10 % weaker position gain (battery sag), encoder zero offsets of a couple of degrees after
    re-assembly, and soles worn smoother.

    ``backlash``: loose joints, as (joint name, half-width in rad) pairs. A loose joint's servo pushes only once the
    joint is more than the half-width away from its target (a dead band in the position error, what worn gears
    or a loose horn screw give): inside the gap the joint is held by nothing but its friction and damping, so it
    sags under load by up to the half-width and rattles when the load reverses.
    """

    frictionloss_scale: float = 1.0
    damping_scale: float = 1.0
    kp_scale: float = 1.0
    joint_offset_std: float = 0.0  # rad; offsets drawn once per variant from offset_seed, clipped at 2 std
    foot_friction_scale: float = 1.0
    offset_seed: int = 0
    backlash: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        for item in self.backlash:
            if len(item) != 2 or item[0] not in JOINT_NAMES or not 0 <= float(item[1]) <= 0.3:
                raise ConfigError("backlash", self.backlash, "(joint name, half-width in rad in [0, 0.3]) pairs")


@dataclasses.dataclass(frozen=True)
class Context:
    """An evaluation condition applied on top of a location."""

    name: str
    extra_wall: bool = False  # one more wall inside the court, where a walking robot meets it (paper Fig. 3)
    black_floor: bool = False  # the floor is black, whatever the location draws (paper Table 2)
    robot: RobotVariant = RobotVariant()
    # The court's walls this many metres farther out on every side, while random starts stay inside the location's
    # own court: the same starts with no wall within reach for tens of seconds of walking. Why: a blind robot cannot
    # see the walls, and most falls of its faster gaits happen there; evaluating the same policy with the walls
    # away tells how much of its falling is the gait's own and how much the walls'.
    walls_away: float = 0.0


CONTEXTS: dict[str, Context] = {
    ctx.name: ctx
    for ctx in (
        Context("nominal"),
        Context("extra-wall", extra_wall=True),
        Context("black-floor", black_floor=True),
        Context("robot3", robot=RobotVariant(frictionloss_scale=1.8, damping_scale=1.15, kp_scale=0.9,
                                             joint_offset_std=0.025, foot_friction_scale=0.85, offset_seed=3)),
        # A robot whose left knee has worked loose: 0.05 rad (about 3 degrees) of free play either side of the
        # servo's target, everything else nominal (wildwalk health must find that knee, and only it).
        Context("loose-knee", robot=RobotVariant(backlash=(("l_knee", 0.05),))),
        # The lab's 4 x 4 m court becomes 20 x 20 m (the largest court the simulator accepts), starts as nominal.
        Context("open", walls_away=8.0),
    )
}  # fmt: skip


def get_location(name: str) -> Location:
    if name not in LOCATIONS:
        raise ConfigError("location", name, " | ".join(LOCATIONS))
    return LOCATIONS[name]


def get_context(name: str) -> Context:
    if name not in CONTEXTS:
        raise ConfigError("context", name, " | ".join(CONTEXTS))
    return CONTEXTS[name]
