"""Perception-deficiency scenes: edits of gym-aloha's own MJCF model, made with MuJoCo's MjSpec.

Every scene starts from gym-aloha's `bimanual_viperx_<task>.xml` (no copy of its files) and changes
appearance only: light colours and shadows, material colours, fog, render quality. Geometry, masses and
contacts are untouched, so the same seed and actions give the same states, and the same depth, in every
scene; only `depth_noise` corrupts the depth it reports.

| scene              | what changes                                                                       |
| ------------------ | ---------------------------------------------------------------------------------- |
| `normal`           | nothing (gym-aloha's three directional lights and headlight)                       |
| `dim`              | every light at a fifth of its strength or less: dark, low-contrast RGB             |
| `overexposed`      | lights 3x too strong and a white veiling glare (fog): washed-out colours           |
| `shadow`           | a strong spotlight casting hard stripes through slats above the cameras            |
| `background_color` | the scene's lights removed, dim ambient light only: a dark image in which the      |
|                    | objects keep their colours but come out nearly the table's tone (paper Table 3)    |
| `camouflage`       | lights removed, bright ambient light only, objects recoloured to the table: in RGB |
|                    | the objects vanish and the arms are flat silhouettes (harsher than the paper)      |
| `depth_noise`      | normal RGB; depth with distance-dependent noise, edge dropouts and invalid holes   |

**Severity.** Every scene but `normal` takes a severity in [0, 1] (`build_model(..., severity=)`, the env's
`severity`): 0 is `normal` (no edit at all), 1 the scene as described above, and in between each setting
moves linearly from gym-aloha's value to the scene's - light strengths, headlight, shadow-caster strength,
glare (the fog's far end moves out as 1 / severity, so the glare at a given distance scales with it), the
objects' colours in `camouflage`, the sensor-model rates of `depth_noise`. Geometry and depth stay those
of `normal` at every severity.

The slats of `shadow` hang 1.5 m above the table, higher than every camera of the scene, and have no
contacts; the model's statistics (extent, centre) are pinned to gym-aloha's so the clipping planes and
hence the depth stay identical.
"""

import lerobot_focal.envs.headless_gl  # noqa: F401  (EGL on a headless machine, before MuJoCo loads)

# isort: split
from dataclasses import dataclass

import mujoco
import numpy as np
from gym_aloha.constants import ASSETS_DIR

from lerobot_focal.envs.configuration_aloha_rgbd import SCENES
from lerobot_focal.envs.phases import INSERTION, TRANSFER_CUBE, check_task
from lerobot_focal.envs.rendering import default_multisampling, default_shadow_map_size

MODEL_FILES = {
    TRANSFER_CUBE: "bimanual_viperx_transfer_cube.xml",
    INSERTION: "bimanual_viperx_insertion.xml",
}
# Geoms of the manipulated objects, recoloured in `camouflage`.
OBJECT_GEOMS = {
    TRANSFER_CUBE: ("red_box",),
    INSERTION: ("red_peg", "socket-1", "socket-2", "socket-3", "socket-4", "pin"),
}
TABLE_GEOM = "table"

DIM_LIGHT_SCALE = 0.2
DIM_HEADLIGHT = 0.08
OVEREXPOSED_LIGHT = 1.0  # per light and channel; gym-aloha's are 0.3
OVEREXPOSED_HEADLIGHT = 0.7
# White haze from the camera on: at the table (~0.8-1.2 m) 60-90% of each pixel is glare.
OVEREXPOSED_FOG_START_M, OVEREXPOSED_FOG_END_M = 0.0, 1.3
# `background_color` (paper Table 3: "the light source was removed in the simulation, making the potential
# object and table colors nearly the same"). Without lights MuJoCo renders each pixel as ambient x albedo,
# so the objects keep gym-aloha's 5:1 ratio to the table in their channel (red or blue 1.0 vs grey 0.2);
# only the absolute difference shrinks with the ambient level. At gym-aloha's own headlight ambient (0.4)
# the cube is a bright red square on a dark table (mean RGB contrast ~41 of 255, half that of `normal`),
# not "nearly the same"; with no ambient the image is black. 0.15 keeps the scene dark but not black:
# table ~8/255, cube ~(37, 0, 0), mean RGB contrast ~15 vs ~85 in `normal` (top camera, 120x160 and
# 480x640): faint but present.
BACKGROUND_AMBIENT = 0.15
# `camouflage`: bright flat ambient light (no shading) and objects recoloured to the table: no colour cue.
CAMOUFLAGE_AMBIENT = 0.8
SHADOW_LIGHT = 0.9
SHADOW_FILL_SCALE = 0.25  # what is left of the other lights, so that shade is clearly darker
SHADOW_HEADLIGHT = 0.12
SHADOW_LIGHT_DIR = (0.3, 0.2, -1.0)
# A spotlight 2.5 m behind the slats: MuJoCo's directional-light shadow maps showed acne at this scale.
SHADOW_LIGHT_BACK_M, SHADOW_LIGHT_CUTOFF_DEG = 2.5, 30.0
SLAT_HEIGHT_M = 1.5
# The spot magnifies the slats' shadows about 1.6x on the table: ~10 cm stripes, ~19 cm apart.
SLAT_COUNT, SLAT_PITCH_M, SLAT_HALF_WIDTH_M, SLAT_HALF_LENGTH_M = 9, 0.12, 0.03, 0.8


@dataclass(frozen=True)
class SceneLook:
    """What the renderer and the depth encoder must do on top of the compiled model."""

    name: str
    fog: bool = False
    depth_noise: bool = False
    severity: float = 1.0


def check_scene(scene: str) -> str:
    """Return `scene` if it is known, else raise a `ValueError` listing the valid ones."""
    if scene not in SCENES:
        raise ValueError(f"`scene` must be one of {list(SCENES)}. Got {scene!r}.")
    return scene


def _lerp(stock, target, severity: float) -> np.ndarray:
    """gym-aloha's value moved `severity` of the way to the scene's (the scene's exactly at 1)."""
    stock, target = np.asarray(stock, dtype=float), np.asarray(target, dtype=float)
    return target if severity == 1.0 else stock + severity * (target - stock)


def _scale_lights(spec: mujoco.MjSpec, scale: float) -> None:
    for light in spec.lights:
        light.diffuse = np.asarray(light.diffuse) * scale
        light.specular = np.asarray(light.specular) * scale
        light.ambient = np.asarray(light.ambient) * scale


def _set_headlight(spec: mujoco.MjSpec, level: float, severity: float = 1.0) -> None:
    """The headlight at `level` (specular at most 0.5), `severity` of the way from gym-aloha's."""
    headlight = spec.visual.headlight
    headlight.ambient = _lerp(headlight.ambient, [level] * 3, severity)
    headlight.diffuse = _lerp(headlight.diffuse, [level] * 3, severity)
    headlight.specular = _lerp(headlight.specular, [min(level, 0.5)] * 3, severity)


def _edit_dim(spec: mujoco.MjSpec, task: str, severity: float) -> None:
    _scale_lights(spec, float(_lerp(1.0, DIM_LIGHT_SCALE, severity)))
    _set_headlight(spec, DIM_HEADLIGHT, severity)


def _edit_overexposed(spec: mujoco.MjSpec, task: str, severity: float) -> None:
    for light in spec.lights:
        light.diffuse = _lerp(light.diffuse, [OVEREXPOSED_LIGHT] * 3, severity)
        light.specular = _lerp(light.specular, [OVEREXPOSED_LIGHT] * 3, severity)
    _set_headlight(spec, OVEREXPOSED_HEADLIGHT, severity)
    # MuJoCo measures fog in units of the model extent; linear fog from the camera, so moving its far end
    # out by 1 / severity scales the glare at every distance by severity.
    extent = spec.stat.extent
    spec.visual.map.fogstart = OVEREXPOSED_FOG_START_M / extent
    spec.visual.map.fogend = OVEREXPOSED_FOG_END_M / extent / severity
    spec.visual.rgba.fog = [1.0, 1.0, 1.0, 1.0]


def _edit_shadow(spec: mujoco.MjSpec, task: str, severity: float) -> None:
    _scale_lights(spec, float(_lerp(1.0, SHADOW_FILL_SCALE, severity)))
    # One shadow pass, as in `normal`, but from the new light (the slats would shadow the stock lights too).
    for light in spec.lights:
        light.castshadow = False
    _set_headlight(spec, SHADOW_HEADLIGHT, severity)
    direction = np.asarray(SHADOW_LIGHT_DIR) / np.linalg.norm(SHADOW_LIGHT_DIR)
    table_centre = np.asarray(spec.body("table").pos)
    # Slats up-light of the table centre at SLAT_HEIGHT_M, so their shadow falls on the workspace.
    slat_centre = table_centre - direction * (SLAT_HEIGHT_M - table_centre[2]) / -direction[2]
    slats = spec.worldbody.add_body(name="shadow_slats", pos=slat_centre)
    for i in range(SLAT_COUNT):
        offset = (i - (SLAT_COUNT - 1) / 2) * SLAT_PITCH_M
        slats.add_geom(
            name=f"shadow_slat_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[offset, 0.0, 0.0],
            size=[SLAT_HALF_WIDTH_M, SLAT_HALF_LENGTH_M, 0.01],
            contype=0,
            conaffinity=0,
            mass=0.0,
            rgba=[0.3, 0.3, 0.3, 1.0],
        )
    light = spec.worldbody.add_light(
        name="shadow_spot", pos=slat_centre - direction * SHADOW_LIGHT_BACK_M, dir=direction, castshadow=True
    )
    light.type = mujoco.mjtLightType.mjLIGHT_SPOT
    light.cutoff = SHADOW_LIGHT_CUTOFF_DEG
    light.exponent = 1.0  # nearly even over the cone, the stripes rather than the falloff should show
    light.diffuse = _lerp([0.0] * 3, [SHADOW_LIGHT] * 3, severity)
    light.specular = _lerp([0.0] * 3, [0.3] * 3, severity)


def _ambient_only(spec: mujoco.MjSpec, ambient: float, severity: float) -> None:
    """Lights fading out and the headlight's ambient moving to `ambient`; at severity 1 the lights are
    removed: ambient light only, so shading no longer separates surfaces of one colour (cube faces from
    the table)."""
    if severity == 1.0:
        for light in list(spec.lights):
            spec.delete(light)
    else:
        _scale_lights(spec, 1.0 - severity)
    headlight = spec.visual.headlight
    headlight.ambient = _lerp(headlight.ambient, [ambient] * 3, severity)
    headlight.diffuse = _lerp(headlight.diffuse, [0.0] * 3, severity)
    headlight.specular = _lerp(headlight.specular, [0.0] * 3, severity)


def _edit_background_color(spec: mujoco.MjSpec, task: str, severity: float) -> None:
    _ambient_only(spec, BACKGROUND_AMBIENT, severity)


def _edit_camouflage(spec: mujoco.MjSpec, task: str, severity: float) -> None:
    _ambient_only(spec, CAMOUFLAGE_AMBIENT, severity)
    table_rgba = np.asarray(spec.geom(TABLE_GEOM).rgba)
    for name in OBJECT_GEOMS[task]:
        spec.geom(name).rgba = _lerp(spec.geom(name).rgba, table_rgba, severity)


_EDITS = {
    "normal": None,
    "dim": _edit_dim,
    "overexposed": _edit_overexposed,
    "shadow": _edit_shadow,
    "background_color": _edit_background_color,
    "camouflage": _edit_camouflage,
    "depth_noise": None,
}


def check_severity(severity: float) -> float:
    """Return `severity` if it lies in [0, 1], else raise a `ValueError` saying so."""
    if not 0.0 <= severity <= 1.0:
        raise ValueError(
            f"`severity` must lie in [0, 1] (0: the normal scene, 1: the scene at full strength). "
            f"Got {severity!r}."
        )
    return float(severity)


def build_model(
    task: str,
    scene: str,
    *,
    severity: float = 1.0,
    height: int,
    width: int,
    shadow_map_size: int | None = None,
    multisampling: int | None = None,
) -> tuple[mujoco.MjModel, SceneLook]:
    """Compile gym-aloha's model of `task` with the edits of `scene`.

    Args:
        task: "AlohaTransferCube-v0" or "AlohaInsertion-v0".
        scene: one of SCENES.
        severity: in [0, 1], how far the scene's edits go from `normal` (0) to the full scene (1).
        height, width: image size; the offscreen buffer is made exactly this large.
        shadow_map_size: shadow-map side in texels; None = `default_shadow_map_size(height, width)`.
        multisampling: MSAA samples; None = `default_multisampling(height, width)`.

    Returns:
        The compiled model and the scene's render-time settings.
    """
    check_task(task)
    check_scene(scene)
    severity = check_severity(severity)
    spec = mujoco.MjSpec.from_file(str(ASSETS_DIR / MODEL_FILES[task]))
    # Pin the statistics of the unedited model: the clipping planes (hence depth) derive from them.
    stock = spec.compile()
    spec.stat.extent = stock.stat.extent
    spec.stat.center = stock.stat.center
    spec.stat.meansize = stock.stat.meansize
    spec.stat.meanmass = stock.stat.meanmass
    spec.stat.meaninertia = stock.stat.meaninertia
    edit = _EDITS[scene]
    if edit is not None and severity > 0:
        edit(spec, task, severity)
    spec.visual.global_.offwidth = width
    spec.visual.global_.offheight = height
    spec.visual.quality.shadowsize = (
        default_shadow_map_size(height, width) if shadow_map_size is None else shadow_map_size
    )
    spec.visual.quality.offsamples = (
        default_multisampling(height, width) if multisampling is None else multisampling
    )
    model = spec.compile()
    return model, SceneLook(
        name=scene,
        fog=scene == "overexposed" and severity > 0,
        depth_noise=scene == "depth_noise" and severity > 0,
        severity=severity,
    )


# Depth sensor model of `depth_noise`, loosely after structured-light / active-stereo cameras: axial
# noise grows with the square of the distance, pixels at depth discontinuities often drop out
# (occlusion between projector and sensor), plus random invalid blobs and isolated dead pixels.
NOISE_STD_M_AT_0 = 0.001
NOISE_STD_M_PER_M2 = 0.005
EDGE_JUMP_M = 0.02
EDGE_DROP_PROB = 0.6
DEAD_PIXEL_PROB = 0.01
MEAN_HOLES = 3.0
HOLE_RADIUS_FRAC = (0.02, 0.07)  # of the image width


def corrupt_depth(depth_m: np.ndarray, rng: np.random.Generator, severity: float = 1.0) -> np.ndarray:
    """Apply `depth_noise`'s sensor model to a clean depth map.

    Args:
        depth_m: (H, W) metres, 0 = no measurement (stays 0).
        rng: the episode's generator (seeded by `reset`).
        severity: in [0, 1]; scales the noise, the dropout and dead-pixel rates and the mean hole count.

    Returns:
        (H, W) float32 metres with noise; 0 where the sensor gives no measurement.
    """
    height, width = depth_m.shape
    noise = (
        rng.standard_normal(depth_m.shape) * (NOISE_STD_M_AT_0 + NOISE_STD_M_PER_M2 * depth_m**2) * severity
    )
    noisy = np.where(depth_m > 0, depth_m + noise, 0.0)
    jump = np.zeros(depth_m.shape, dtype=bool)
    jump[:, 1:] |= np.abs(np.diff(depth_m, axis=1)) > EDGE_JUMP_M
    jump[1:, :] |= np.abs(np.diff(depth_m, axis=0)) > EDGE_JUMP_M
    # Widen the discontinuities by a pixel, as the shadow of a stereo baseline does.
    jump[:, :-1] |= jump[:, 1:]
    jump[:-1, :] |= jump[1:, :]
    invalid = (jump & (rng.random(depth_m.shape) < EDGE_DROP_PROB * severity)) | (
        rng.random(depth_m.shape) < DEAD_PIXEL_PROB * severity
    )
    rows, cols = np.ogrid[:height, :width]
    for _ in range(rng.poisson(MEAN_HOLES * severity)):
        cy, cx = rng.uniform(0, height), rng.uniform(0, width)
        ry, rx = rng.uniform(*HOLE_RADIUS_FRAC, size=2) * width
        invalid |= ((rows - cy) / ry) ** 2 + ((cols - cx) / rx) ** 2 <= 1.0
    return np.where(invalid, 0.0, noisy).astype(np.float32)
