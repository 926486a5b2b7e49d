"""The court: floor, walls (and the extra test wall), the room around it, lights and viewing cameras, with the OP3.

Why one compiled model per (location, context): geometry such as court size and the extra wall must exist at
compile time, while everything that changes per episode (textures, light) is written into the compiled model's
arrays by :func:`randomize_appearance` — no recompilation, so a new episode costs milliseconds.

Frames: the court is centred on the world origin, x and y along its sides, z up; the floor is z = 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import wildwalk.sim  # noqa: F401  (headless GL before mujoco)
import mujoco  # noqa: E402

from wildwalk.sim.locations import Context, Location  # noqa: E402
from wildwalk.sim.model import BODY_BIT, FLOOR_BIT, FOOT_BIT, TORSO, WALL_BIT, load_op3_spec  # noqa: E402
from wildwalk.sim.textures import draw_texture, solid_texture  # noqa: E402

FLOOR_TEX_SIZE = 256
WALL_TEX_SIZE = 128
WALL_THICKNESS = 0.05  # foam blocks
TOP_DOWN_FOVY = 40.0
OFFSCREEN_SIZE = 640  # largest render (top-down, third-person views)
BLACK = (0.02, 0.02, 0.02)
# A plane's third size is its rendering grid spacing; MuJoCo draws one quad per cell, and the default fine grid
# made llvmpipe 3x slower at 64x64. One cell per plane: with directional light the shading is the same.
PLANE_GRID = 100.0


@dataclasses.dataclass(frozen=True)
class Layout:
    """Court geometry in metres: half sizes of the inner floor and the extra wall's centre line (or None)."""

    half_x: float
    half_y: float
    wall_height: float
    extra_wall: tuple[tuple[float, float], tuple[float, float]] | None  # ((x0, y0), (x1, y1))

    def inside(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        return bool(abs(xy[0]) <= self.half_x - margin and abs(xy[1]) <= self.half_y - margin)

    def distance_to_extra_wall(self, xy: np.ndarray) -> float:
        if self.extra_wall is None:
            return float("inf")
        a, b = np.asarray(self.extra_wall[0]), np.asarray(self.extra_wall[1])
        t = np.clip(np.dot(xy - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        return float(np.linalg.norm(xy - (a + t * (b - a))))


@dataclasses.dataclass
class World:
    """A compiled court with the robot, and the ids the simulator needs to randomise and query it."""

    model: mujoco.MjModel
    location: Location
    context: Context
    layout: Layout
    floor_tex: int
    wall_tex: int
    floor_mat: int
    wall_mat: int
    wall_box_mat: int
    main_light: int
    wall_geoms: np.ndarray  # court walls and the extra wall
    robot_geoms: np.ndarray
    foot_geoms: np.ndarray
    torso_body: int
    joint_offsets: np.ndarray  # (20,) encoder zero offsets of this robot (context's RobotVariant)
    backlash: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(20))  # (20,) dead-band half-widths


def _look_at_quat(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of a MuJoCo camera at ``eye`` looking at ``target`` with world z up."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    mat = np.stack([right, up, -forward], axis=1)  # camera x, y, z axes as columns
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.ravel())
    return quat


def _add_box(body, name, pos, half, material=None, rgba=None, collide=True):
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(pos), size=list(half), group=0)
    geom.contype, geom.conaffinity = (WALL_BIT, 0) if collide else (0, 0)
    if material:
        geom.material = material
    if rgba is not None:
        geom.rgba = list(rgba)
    return geom


def _wall_boxes(layout: Layout) -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
    """name -> (centre, half sizes) of the four court walls and the extra wall; inner faces on the court edge."""
    hx, hy, h, t = layout.half_x, layout.half_y, layout.wall_height / 2, WALL_THICKNESS / 2
    boxes = {
        "wall_px": ((hx + t, 0.0, h), (t, hy + 2 * t, h)),
        "wall_nx": ((-hx - t, 0.0, h), (t, hy + 2 * t, h)),
        "wall_py": ((0.0, hy + t, h), (hx, t, h)),
        "wall_ny": ((0.0, -hy - t, h), (hx, t, h)),
    }
    if layout.extra_wall is not None:
        (x0, y0), (x1, y1) = layout.extra_wall
        centre = ((x0 + x1) / 2, (y0 + y1) / 2, h)
        half = (max(abs(x1 - x0) / 2, t), max(abs(y1 - y0) / 2, t), h)
        boxes["wall_extra"] = (centre, half)
    return boxes


def _inner_faces(layout: Layout) -> list[tuple[str, np.ndarray, np.ndarray, tuple[float, float]]]:
    """(name, centre, quat, (half width, half height)) of a textured plane on each wall face the robot can see.

    Why planes: MuJoCo maps a 2D texture onto a box's faces stretched by the box's proportions, so patterns on
    long thin walls came out as streaks; a plane maps it uniformly, as on the floor. The boxes stay for contact
    and for the tops and outsides, drawn in the texture's mean colour.
    """
    normals = {"wall_px": (-1, 0), "wall_nx": (1, 0), "wall_py": (0, -1), "wall_ny": (0, 1)}
    faces = []
    for name, (centre, half) in _wall_boxes(layout).items():
        for n in ([normals[name]] if name in normals else [(1, 0), (-1, 0)]):
            n3 = np.array([n[0], n[1], 0.0])
            x_axis = np.cross([0.0, 0.0, 1.0], n3)
            mat = np.stack([x_axis, [0.0, 0.0, 1.0], n3], axis=1)
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, mat.ravel())
            along_n = half[0] if n[0] else half[1]
            across = half[1] if n[0] else half[0]
            face_centre = np.array(centre) + n3 * (along_n + 0.001)
            faces.append((f"face_{name}_{n[0]}{n[1]}", face_centre, quat, (across, half[2])))
    return faces


def make_layout(location: Location, context: Context, court_size: tuple[float, float] | None) -> Layout:
    sx, sy = court_size or location.court_size
    sx, sy = sx + 2 * context.walls_away, sy + 2 * context.walls_away
    extra = None
    if context.extra_wall:
        # From the middle of the +y wall to the court centre: a robot circling the court (as the paper's policies
        # do) crosses this line in either half, so it meets the wall whichever way it turns.
        extra = ((0.0, sy / 2), (0.0, 0.0))
    return Layout(sx / 2, sy / 2, location.wall_height, extra)


def build_world(
    location: Location, context: Context, court_size: tuple[float, float] | None, timestep: float
) -> World:
    """Compile the OP3 in the court of ``location`` under ``context``."""
    layout = make_layout(location, context, court_size)
    spec = load_op3_spec()
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.global_.offwidth = spec.visual.global_.offheight = OFFSCREEN_SIZE
    spec.visual.headlight.ambient = [location.ambient] * 3
    spec.visual.headlight.diffuse = [0.2] * 3
    spec.visual.headlight.specular = [0.0] * 3
    spec.visual.quality.numquads = 1  # boxes drawn as one quad per face: fewer vertices for llvmpipe
    spec.stat.extent = 2.0  # sets the camera clipping planes; the court is a few metres across

    spec.add_texture(name="floor_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     width=FLOOR_TEX_SIZE, height=FLOOR_TEX_SIZE, rgb1=[0.4] * 3, rgb2=[0.6] * 3)
    spec.add_texture(name="wall_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     width=WALL_TEX_SIZE, height=WALL_TEX_SIZE, rgb1=[0.4] * 3, rgb2=[0.6] * 3)
    for name, tex, repeat in (("floor_mat", "floor_tex", 0.5), ("wall_mat", "wall_tex", 1.0)):
        mat = spec.add_material(name=name, texuniform=True, texrepeat=[repeat, repeat], specular=0.1, shininess=0.1)
        textures = [""] * len(mujoco.mjtTextureRole.__members__)
        textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = tex
        mat.textures = textures[:-1]  # the last member is the count mjNTEXROLE

    world = spec.worldbody
    floor = world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                           size=[layout.half_x, layout.half_y, PLANE_GRID], material="floor_mat", group=0)
    floor.contype, floor.conaffinity = FLOOR_BIT, 0
    margin = location.room_margin
    rx, ry = layout.half_x + margin, layout.half_y + margin
    room = world.add_geom(name="room_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[rx, ry, PLANE_GRID],
                          pos=[0, 0, -0.002], rgba=[*(0.8 * np.array(location.room_rgb)), 1], group=0)
    room.contype = room.conaffinity = 0
    spec.add_material(name="wall_box_mat", rgba=[0.5, 0.5, 0.5, 1])
    for name, (centre, half) in _wall_boxes(layout).items():
        _add_box(world, name, centre, half, material="wall_box_mat")
    for name, centre, quat, (half_w, half_h) in _inner_faces(layout):
        face = world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, pos=list(centre), quat=list(quat),
                              size=[half_w, half_h, PLANE_GRID], material="wall_mat", group=0)
        face.contype = face.conaffinity = 0
    room_h = 1.2
    for i, (centre, half) in enumerate((((rx, 0, room_h), (0.05, ry, room_h)), ((-rx, 0, room_h), (0.05, ry, room_h)),
                                        ((0, ry, room_h), (rx, 0.05, room_h)), ((0, -ry, room_h), (rx, 0.05, room_h)))):
        shade = 0.85 + 0.05 * i  # slightly different walls give the room some depth cues
        _add_box(world, f"room_wall{i}", centre, half, rgba=[*(shade * np.array(location.room_rgb)), 1], collide=False)

    world.add_light(name="main", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, dir=list(location.light_dir),
                    pos=[0, 0, 3], diffuse=[location.light_intensity] * 3, specular=[0.1] * 3, castshadow=False)

    top_h = (max(layout.half_x, layout.half_y) + 0.2) / np.tan(np.radians(TOP_DOWN_FOVY / 2))
    world.add_camera(name="top_down", pos=[0, 0, top_h], quat=[1, 0, 0, 0], fovy=TOP_DOWN_FOVY)
    eye, target = np.array([1.1, -1.1, 0.75]), np.array([0.0, 0.0, 0.1])
    spec.body(TORSO).add_camera(name="third_person", pos=list(eye), quat=list(_look_at_quat(eye, target)), fovy=45,
                                mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM)

    model = spec.compile()
    variant = context.robot
    model.dof_frictionloss[6:] *= variant.frictionloss_scale
    model.dof_damping[6:] *= variant.damping_scale
    model.actuator_gainprm[:, 0] *= variant.kp_scale
    model.actuator_biasprm[:, 1] *= variant.kp_scale
    offsets = np.zeros(model.nu)
    if variant.joint_offset_std > 0:
        rng = np.random.default_rng(variant.offset_seed)
        offsets = np.clip(rng.normal(0, variant.joint_offset_std, model.nu), -2 * variant.joint_offset_std,
                          2 * variant.joint_offset_std)

    backlash = np.zeros(model.nu)
    for joint, half_width in variant.backlash:
        backlash[model.actuator(f"{joint}_act").id] = float(half_width)

    geom_names = [model.geom(i).name for i in range(model.ngeom)]
    robot_geoms = np.flatnonzero(model.geom_bodyid > 0)
    foot_geoms = robot_geoms[model.geom_contype[robot_geoms] == FOOT_BIT]
    model.geom_friction[foot_geoms, 0] *= variant.foot_friction_scale
    assert np.all(model.geom_contype[robot_geoms] & (FOOT_BIT | BODY_BIT))
    return World(
        model=model,
        location=location,
        context=context,
        layout=layout,
        floor_tex=model.texture("floor_tex").id,
        wall_tex=model.texture("wall_tex").id,
        floor_mat=model.material("floor_mat").id,
        wall_mat=model.material("wall_mat").id,
        wall_box_mat=model.material("wall_box_mat").id,
        main_light=model.light("main").id,
        wall_geoms=np.array([i for i, n in enumerate(geom_names) if n.startswith("wall_")]),
        robot_geoms=robot_geoms,
        foot_geoms=foot_geoms,
        torso_body=model.body(TORSO).id,
        joint_offsets=offsets,
        backlash=backlash,
    )


def _write_texture(model: mujoco.MjModel, tex: int, image: np.ndarray) -> None:
    adr, h, w, c = model.tex_adr[tex], model.tex_height[tex], model.tex_width[tex], model.tex_nchannel[tex]
    assert image.shape == (h, w, c), (image.shape, (h, w, c))
    model.tex_data[adr : adr + h * w * c] = image.reshape(-1)


def randomize_appearance(world: World, rng: np.random.Generator) -> dict[str, object]:
    """Draw new floor and wall textures and jitter the light; returns what was drawn (for logs and tests).

    The caller must re-upload ``world.floor_tex`` and ``world.wall_tex`` to any renderer (see render.py).
    """
    loc, model = world.location, world.model
    if world.context.black_floor:
        floor_img, floor_pattern = solid_texture(FLOOR_TEX_SIZE, BLACK), "black"
    else:
        floor_img, floor_pattern = draw_texture(rng, FLOOR_TEX_SIZE, loc.floor, loc.patterns)
    wall_img, wall_pattern = draw_texture(rng, WALL_TEX_SIZE, loc.wall, loc.patterns)
    _write_texture(model, world.floor_tex, floor_img)
    _write_texture(model, world.wall_tex, wall_img)
    model.mat_rgba[world.wall_box_mat, :3] = wall_img.reshape(-1, 3).mean(axis=0) / 255
    repeat = rng.uniform(0.25, 1.0)  # one texture tile spans 1 to 4 m of floor
    model.mat_texrepeat[world.floor_mat] = repeat
    wall_repeat = rng.uniform(0.5, 2.0)  # one wall tile spans 0.5 to 2 m
    model.mat_texrepeat[world.wall_mat] = wall_repeat

    j = loc.light_jitter
    intensity = loc.light_intensity * rng.uniform(1 - j, 1 + j)
    model.light_diffuse[world.main_light] = np.array(loc.light_rgb) * intensity
    direction = np.array(loc.light_dir, dtype=float) + rng.normal(0, j, 3) * [1, 1, 0.2]
    direction[2] = -abs(direction[2]) - 0.2
    model.light_dir[world.main_light] = direction / np.linalg.norm(direction)
    model.vis.headlight.ambient[:] = loc.ambient * rng.uniform(1 - j, 1 + j)
    return {"floor_pattern": floor_pattern, "wall_pattern": wall_pattern, "floor_repeat": repeat,
            "wall_repeat": wall_repeat,
            "light_intensity": intensity}
