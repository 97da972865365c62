"""TOML configuration with defaults for everything and command-line overrides.

One file, ``terresoro.toml``, found by ``--config PATH``, else ``$TERRESORO_CONFIG``, else
``./terresoro.toml`` when it exists; without any file every default applies. The file has a
section per agent (``[bus]``, ``[camera]``, ``[planner]``, ``[supervisor]``, ``[actuator]``,
``[recorder]``, ``[sim]``, ``[synthesis]``, ``[view]``); a key the project does not know, or a value of the wrong type, is
an error that names the key. Command-line flags override the file (``--set section.key=VALUE``
for any key, plus each command's own flags). ``terresoro config show`` prints the result.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from common import toml_file

ENV_VAR = "TERRESORO_CONFIG"
DEFAULT_FILE = "terresoro.toml"


class ConfigError(ValueError):
    """A configuration file or override that is not valid; the text names the key."""


@dataclass
class BusSection:
    """How every agent reaches the Zenoh network."""

    mode: str = "client"  # client | peer | router
    connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = field(default_factory=list)
    robot: str = "r1"
    multicast_scouting: bool = False
    wait: bool = False  # wait for the router instead of failing at once
    zenoh_config: str = ""  # optional JSON5 file of extra Zenoh settings, applied first
    # Mutual TLS: folder of the lab CA and host certificates (`terresoro certs`); "" = none.
    # With it, tls/ endpoints present certs/<host>.pem and accept only the lab CA's peers.
    certs: str = ""
    host: str = ""  # this host's name: its certificate and what `agents` shows ("" = hostname)
    # The control path (the router's threads, the planner's pose subscription) real time
    # where the OS allows it (common/realtime.py); false: the plain scheduler (--no-priority).
    priority: bool = True


@dataclass
class CameraSection:
    """Frame source, camera settings, segmentation and tracking."""

    source: str = "bus"  # bus | device index ("0") | video file | image folder
    width: int = 640
    height: int = 480
    fps: float = 30.0
    # Camera controls passed to cv2.VideoCapture; -1 leaves the driver's value.
    exposure: float = -1.0
    gain: float = -1.0
    contrast: float = -1.0
    brightness: float = -1.0
    saturation: float = -1.0
    white_balance: float = -1.0
    calibration: str = ""  # calibration file; empty = the sim's default scale
    marker_hsv_low: list[int] = field(default_factory=lambda: [100, 120, 60])
    marker_hsv_high: list[int] = field(default_factory=lambda: [130, 255, 255])
    marker_min_area: float = 6.0  # px^2
    marker_max_area: float = 5000.0  # px^2
    # Body-frame marker positions (m), one [x, y] per marker; empty = learned from the first frame.
    marker_layout: list[list[float]] = field(default_factory=list)
    gate: float = 0.03  # m, nearest-neighbour identity gate between frames
    hd_record: str = ""  # path of an HD video recorded by a second source process
    publish_world: bool = False  # detect obstacles and goal in the first frame
    # Added by the camera agent (issue 3); all optional with defaults.
    hd_source: str = ""  # device index or path of the HD recording camera ("" = none)
    window: bool = True  # segment only a window around the last pose when tracking
    max_residual: float = 0.004  # m, a marker further than this from the fit is dropped
    partial_area: float = 0.6  # a blob under this fraction of its marker's area is occluded
    obstacle_hsv_low: list[int] = field(default_factory=lambda: [145, 80, 80])
    obstacle_hsv_high: list[int] = field(default_factory=lambda: [178, 255, 255])
    goal_hsv_low: list[int] = field(default_factory=lambda: [45, 80, 60])
    goal_hsv_high: list[int] = field(default_factory=lambda: [85, 255, 255])
    world_resolution: float = 0.005  # m per cell of the detected occupancy grid
    world_file: str = ""  # publish this world file instead of detecting one
    reopen_interval: float = 1.0  # s between attempts to reopen a lost camera
    # Play a video file at its own fps (a folder at ``fps``), stamping each frame when it is
    # due, as a camera delivers them; false = as fast as they decode (offline work).
    realtime: bool = False

    def check(self) -> None:
        """Raise ConfigError naming the key and its range for a value out of range (called
        by :func:`load_config`, and by the localizer for a section built in code)."""
        for what in ("marker", "obstacle", "goal"):
            low, high = f"{what}_hsv_low", f"{what}_hsv_high"
            lo, hi = _hsv(self, low), _hsv(self, high)
            for c, name in enumerate(("hue", "saturation", "value")):
                if lo[c] > hi[c]:
                    wrap = (
                        " (a hue range across red's wrap-around, e.g. 170-10, is not supported:"
                        " pick the side the colour mostly falls on)"
                        if c == 0
                        else ""
                    )
                    raise ConfigError(
                        f"config keys 'camera.{low}' and 'camera.{high}': the lower {name} "
                        f"bound {lo[c]} is above the upper one {hi[c]}{wrap}"
                    )
        _in_range(self, "width", 1, 16384, "px")
        _in_range(self, "height", 1, 16384, "px")
        _in_range(self, "fps", 0, 1000, "frames/s", low_open=True)
        for key in ("exposure", "gain", "contrast", "brightness", "saturation", "white_balance"):
            if not math.isfinite(getattr(self, key)):
                raise ConfigError(
                    f"config key 'camera.{key}' must be a finite number (-1 = driver's)"
                )
        _in_range(self, "marker_min_area", 0, 1e7, "px^2")
        _in_range(self, "marker_max_area", self.marker_min_area, 1e7, "px^2 (>= marker_min_area)")
        _in_range(self, "gate", 0, 1, "m", low_open=True)
        _in_range(self, "max_residual", 0, 0.1, "m", low_open=True)
        _in_range(self, "partial_area", 0, 1, "(a fraction of the marker's area)")
        _in_range(self, "world_resolution", 0, 1, "m per cell", low_open=True)
        _in_range(self, "reopen_interval", 0, 3600, "s", low_open=True)
        layout = self.marker_layout
        if layout:
            if len(layout) < 2:
                raise ConfigError("config key 'camera.marker_layout' needs at least 2 markers")
            for i, p in enumerate(layout):
                if len(p) != 2 or not all(math.isfinite(v) and abs(v) <= 1.0 for v in p):
                    raise ConfigError(
                        f"config key 'camera.marker_layout[{i}]' = {p!r} must be [x, y] in "
                        "metres of the body frame, each within -1..1"
                    )


def _hsv(section, key: str) -> list[int]:
    """``section.key`` checked as an OpenCV HSV triple (hue 0-179, saturation and value
    0-255)."""
    v = getattr(section, key)
    if len(v) != 3:
        raise ConfigError(f"config key 'camera.{key}' = {v!r} must be [hue, saturation, value]")
    for c, (name, top) in enumerate((("hue", 179), ("saturation", 255), ("value", 255))):
        if not 0 <= v[c] <= top:
            why = f"{name} must be 0-{top}"
            if c == 0 and 179 < v[0] <= 360:
                why += f" (OpenCV's scale, degrees / 2: {v[0]} degrees is {v[0] // 2})"
            raise ConfigError(f"config key 'camera.{key}' = {list(v)}: {why}")
    return list(v)


def _in_range(section, key: str, low: float, high: float, unit: str, low_open=False) -> None:
    v = getattr(section, key)
    ok = math.isfinite(v) and (v > low if low_open else v >= low) and v <= high
    if not ok:
        raise ConfigError(
            f"config key 'camera.{key}' = {v!r} is out of range: must be "
            f"{'>' if low_open else '>='} {low:g} and <= {high:g} {unit}"
        )


@dataclass
class PlannerSection:
    """Cost map, cost-to-go and lattice search."""

    world: str = "world1"  # shipped world name or path to a world file
    gaits: str = "published"  # shipped library name or path to a library file
    resolution: float = 0.005  # m per cost-map cell
    decay_length: float = 0.05  # m, radial decay of obstacle cost C = exp(-d / decay_length)
    # cost above which a cell is occupied; e^-1 makes the clearance = decay_length (50 mm,
    # the authors' obstacle dilation)
    occupied_threshold: float = 0.36787944117144233
    delta_goal: float = 0.05  # m, acceptance radius when the goal message has none
    allow_no_rotation: bool = True  # n_R = 0 is a candidate (rotation-free expansions)
    max_translation_cycles: int = 12  # N_T
    collision_samples: int = 4  # collision sub-samples per gait cycle along both segments
    max_expansions: int = 20000  # per search (greedy, then best-first fallback)
    closed_cell: float = 0.01  # m, best-first closed-set cell
    theta_bins: int = 32  # best-first closed-set heading bins
    # "paper": the paper's planner, a sample is free when its cell is; "risk": the position
    # ellipse holding 1 - risk of the propagated pose distribution must clear the occupied
    # cells at every sample (docs/planner.md, "Planning with the gaits' uncertainty")
    mode: str = "paper"
    risk: float = 0.01  # risk mode: the share of the distribution the ellipse may leave out
    # standard deviation of a measured pose (m, rad): the covariance plans start from
    pose_std: list[float] = field(default_factory=lambda: [0.001, 0.01])


@dataclass
class SupervisorSection:
    """Closed-loop execution and re-planning policy."""

    replan_on_error: bool = True  # at gait switches when position error > threshold
    error_threshold: float = 0.03  # m
    replan_interval: int = 0  # re-plan every n gait cycles (0 = off)
    chunk_cycles: int = 3  # at most this many cycles per gait command
    pose_timeout: float = 3.0  # s without a pose -> stop
    max_replans: int = 100
    status_rate: float = 5.0  # Hz
    # s without any gait/status for the running command -> treat it as failed, re-plan
    command_timeout: float = 10.0
    # closed loop: before each chunk, re-plan if that chunk run from the measured pose
    # would enter occupied cells
    check_next_chunk: bool = True
    # s before re-planning after the 2nd failed command in a row (doubles, up to 16x)
    command_retry: float = 0.5
    # "threshold": the paper's policies (replan_on_error, replan_interval); "interval": every
    # replan_interval cycles only (12 when it is 0); "surprise": when the measured pose is
    # unlikely under the plan's predicted distribution (Mahalanobis, see surprise_risk)
    replan: str = "threshold"
    # surprise: re-plan when the measured pose lies outside the region holding 1 - this of
    # the plan's predicted pose distribution after a cycle
    surprise_risk: float = 0.01
    # keep a running mean and covariance of every gait's measured cycles (always, reported
    # in events); plan with them (blended with the library) when learn_gaits is on
    learn_gaits: bool = False
    learn_prior_cycles: int = 10  # weight of the library's figures, in cycles
    # With a gait library per surface (a world with surfaces): after every gait cycle,
    # identify the surface from the cycle's measured motion, publish it on `surface`, and
    # switch library and re-plan when another surface becomes confident (off: plan with the
    # map's surfaces only; one library: nothing to identify)
    identify_surface: bool = True
    # posterior probability another surface needs before the supervisor switches to it
    surface_threshold: float = 0.9
    # prior probability that the surface changes from one gait cycle to the next
    surface_hazard: float = 0.02
    # share of a change's prior that follows the map's surface at the pose (0: ignore the map)
    surface_map_weight: float = 0.8
    # a map region the robot has identified as the map says is believed at its boundary at
    # once: the switch comes at the crossing (docs/surfaces.md, "Trust per map region");
    # off: every crossing waits for a cycle of motion on the new floor
    surface_region_trust: bool = True

    def check(self) -> None:
        """Raise ConfigError naming the key for a surface setting out of range (called by
        :func:`load_config`, and by the supervisor's surface tracker for a section built
        in code)."""
        for key, low, high, text in (
            ("surface_threshold", 0.5, 1.0, "in (0.5, 1)"),
            ("surface_hazard", 0.0, 1.0, "in (0, 1)"),
        ):
            v = getattr(self, key)
            if not (math.isfinite(v) and low < v < high):
                raise ConfigError(f"config key 'supervisor.{key}' = {v!r}: must be {text}")
        v = self.surface_map_weight
        if not (math.isfinite(v) and 0.0 <= v <= 1.0):
            raise ConfigError(
                f"config key 'supervisor.surface_map_weight' = {v!r}: must be in [0, 1]"
            )


@dataclass
class ActuatorSection:
    """Serial bridge to the robot's board."""

    port: str = ""  # /dev/ttyACM0, socket://host:port, a pty path
    # legacy | v1 | "" (the robot's: legacy for the paper's robot, else its description's
    # first, v1 for terresoro3; agents/actuator/robot_fit.py)
    dialect: str = ""
    baud: int = 9600
    reply_timeout: float = 8.0  # s to wait for a reply to a command
    reconnect_interval: float = 1.0  # s, first back-off when the port is missing
    heartbeat_interval: float = 0.5  # s (v1)
    state_duration: float = 0.45  # s per limb state
    heartbeat_timeout: float = 2.0  # s without heartbeat before a v1 board relaxes all limbs
    unspool_duration: float = 0.05  # s of reverse drive when a limb relaxes (v1)
    chunk_cycles: int = 1  # legacy: cycles per `start`, the granularity of a stop
    reconnect_max: float = 10.0  # s, longest back-off between attempts to open the port
    banner_wait: float = 2.0  # legacy: s to wait for the boot banner after opening the port
    # s without the supervisor's status before the robot is stopped (v1: stop at once;
    # legacy: no further cycle); armed by the first status, 0 = off
    watchdog: float = 1.0
    # accept gait commands whose source is one of these only (e.g. ["planner"]); [] = any
    command_sources: list[str] = field(default_factory=list)


@dataclass
class RecorderSection:
    """MCAP recording."""

    output: str = "runs/run.mcap"
    topics: list[str] = field(default_factory=lambda: ["terresoro/**"])
    exclude: list[str] = field(default_factory=list)
    frames: bool = False
    frame_rate: float = 0.0  # Hz of recorded frames when re-encoding (0 = every frame)
    jpeg: bool = False  # re-encode raw frames as JPEG (with frames = true)
    jpeg_quality: int = 80
    flush_interval: float = 0.5  # s
    split_size: int = 0  # bytes (0 = off)
    split_duration: float = 0.0  # s (0 = off)


@dataclass
class SimSection:
    """Simulated robot body and overhead camera."""

    world: str = "world1"
    seed: int = 0
    speed: float = 1.0
    noise_scale: float = 1.0
    model: str = "default"  # shipped motion model name or path
    # floor the simulated robot runs on: its model models/<robot>_<surface>.json ("": the
    # robot's default surface; the paper's robot has one unnamed surface)
    surface: str = ""
    frame_width: int = 640
    frame_height: int = 480
    fps: float = 30.0
    # Body knobs (agents/sim/body.py): four per-limb gains, substrate drift.
    limb_asymmetry: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    drift: float = 0.0  # stationary std of the substrate drift (fraction of motion)
    drift_time: float = 120.0  # s (sim time), time constant of the drift
    broken_limb: int = 0  # 1..N: that limb no longer curls (the body ignores it); 0: none
    max_wall_fps: float = 15.0  # frames per wall second at most (above --speed 1)
    truth_rate: float = 30.0  # Hz of sim time for sim/truth between limb changes
    frames: bool = True  # publish rendered frames on camera/frame
    # terresoro demo / eval
    demo_speed: float = 20.0
    demo_timeout: float = 170.0  # s of wall time before the demo gives up
    eval_runs: int = 50
    eval_pose_noise: float = 0.001  # m, std of the noisy-truth pose (eval without --vision)
    eval_max_cycles: int = 1500  # gait cycles before an eval run counts as failed

    def check(self) -> None:
        # The upper bound (the robot's limb count) is checked where the body is built.
        if self.broken_limb < 0:
            raise ConfigError(
                f"config key 'sim.broken_limb' = {self.broken_limb}: a limb 1..N, or 0 for none"
            )


@dataclass
class SynthesisSection:
    """Gait synthesis weights and tolerances (``terresoro gaits synthesize``, docs/gaits.md).

    Translation objective ``(-alpha_t (cos phi, sin phi) P + beta_t S_p + gamma_t 1^T) z``
    with ``|Theta z| <= eps_theta``; rotation ``(alpha_theta Theta + beta_theta S_theta +
    gamma_theta 1^T) z`` with ``|P_x z|, |P_y z| <= eps_p``; P in cm, Theta in rad.
    """

    alpha_t: float = 2.0  # per cm travelled along phi
    beta_t: float = 0.5  # per cm^2 of translation variance
    gamma_t: float = 1.0  # per edge (per state of the cycle)
    alpha_theta: float = 2.0  # per rad; both senses are solved (+-|alpha_theta|)
    beta_theta: float = 0.5  # per rad^2 of rotation variance
    gamma_theta: float = 1.0  # per edge
    eps_theta_deg: float = 5.0  # translation gaits turn at most this per cycle (deg)
    eps_p_cm: float = 1.0  # rotation gaits drift at most this per cycle along x and y (cm)
    directions_deg: list[float] = field(
        default_factory=lambda: [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]
    )


@dataclass
class ViewSection:
    """The Foxglove view (``terresoro view``, ``terresoro log export --foxglove``)."""

    host: str = "127.0.0.1"  # WebSocket address; 0.0.0.0 lets other machines connect
    port: int = 8765  # Foxglove's default
    allow_goals: bool = False  # a point or pose published from Foxglove becomes a goal
    image_rate: float = 5.0  # camera images per second at most (0 = every frame)
    jpeg_quality: int = 75  # of raw frames encoded for the view

    def check(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"config key 'view.port' = {self.port}: must be in 0..65535")
        if not (math.isfinite(self.image_rate) and self.image_rate >= 0):
            raise ConfigError(f"config key 'view.image_rate' = {self.image_rate}: must be >= 0")
        if not 1 <= self.jpeg_quality <= 100:
            raise ConfigError(
                f"config key 'view.jpeg_quality' = {self.jpeg_quality}: must be in 1..100"
            )


@dataclass
class RobotSection:
    """Which robot this is: a shipped description (``terresoro4``, the paper's four-limb
    robot, or ``terresoro3``) or a description file (``common/robot.py`` documents the format).
    Everything that depends on the number of limbs derives it from here."""

    kind: str = "terresoro4"

    def check(self) -> None:
        from common.robot import RobotError, load_robot

        try:
            load_robot(self.kind)
        except RobotError as exc:
            raise ConfigError(f"config key 'robot.kind' = {self.kind!r}: {exc}") from None

    def description(self):
        """The :class:`common.robot.Robot` this section names."""
        from common.robot import load_robot

        return load_robot(self.kind)


SECTIONS: dict[str, type] = {
    "bus": BusSection,
    "robot": RobotSection,
    "camera": CameraSection,
    "planner": PlannerSection,
    "supervisor": SupervisorSection,
    "actuator": ActuatorSection,
    "recorder": RecorderSection,
    "sim": SimSection,
    "synthesis": SynthesisSection,
    "view": ViewSection,
}


@dataclass
class Config:
    """The effective configuration: one attribute per section."""

    bus: BusSection = field(default_factory=BusSection)
    robot: RobotSection = field(default_factory=RobotSection)
    camera: CameraSection = field(default_factory=CameraSection)
    planner: PlannerSection = field(default_factory=PlannerSection)
    supervisor: SupervisorSection = field(default_factory=SupervisorSection)
    actuator: ActuatorSection = field(default_factory=ActuatorSection)
    recorder: RecorderSection = field(default_factory=RecorderSection)
    sim: SimSection = field(default_factory=SimSection)
    synthesis: SynthesisSection = field(default_factory=SynthesisSection)
    view: ViewSection = field(default_factory=ViewSection)
    path: str = ""  # the file it was read from ("" = defaults only)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}

    def to_toml(self) -> str:
        """The configuration as TOML text (what ``terresoro config show`` prints)."""
        if self.path:
            header = f"read from {self.path}, with command-line overrides"
        else:
            header = "defaults (no configuration file), with command-line overrides"
        return toml_file.dumps(self.to_dict(), header)

    def set(self, dotted: str, value: Any) -> None:
        """Set ``section.key`` to ``value``, checking the type (raises ConfigError)."""
        section_name, _, key = dotted.partition(".")
        if section_name not in SECTIONS or not key:
            raise ConfigError(
                f"config key {dotted!r}: expected section.key with section one of "
                f"{', '.join(SECTIONS)}"
            )
        section = getattr(self, section_name)
        hints = typing.get_type_hints(type(section))
        if key not in hints:
            known = ", ".join(hints)
            raise ConfigError(f"config key {dotted!r} is unknown; [{section_name}] has: {known}")
        setattr(section, key, _coerce(value, hints[key], dotted))


def _coerce(value: Any, tp: Any, key: str) -> Any:
    origin = typing.get_origin(tp)
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"config key {key!r} must be true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"config key {key!r} must be an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(f"config key {key!r} must be a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        # A device index given as a number is still a source name.
        if isinstance(value, int) and not isinstance(value, bool):
            return str(value)
        raise ConfigError(f"config key {key!r} must be a string, got {value!r}")
    if origin is list:
        (item,) = typing.get_args(tp)
        if isinstance(value, str) and typing.get_origin(item) is None and item is str:
            # A single endpoint on the command line is a one-item list.
            return [value]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key {key!r} must be a list, got {value!r}")
        return [_coerce(v, item, f"{key}[{i}]") for i, v in enumerate(value)]
    raise TypeError(f"unsupported config type {tp!r}")


def _parse_override_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax when it parses (numbers, true, lists), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def find_config_file(path: str | os.PathLike | None = None) -> Path | None:
    """The configuration file to read: ``path``, else $TERRESORO_CONFIG, else ./terresoro.toml."""
    if path:
        return Path(path)
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env)
    local = Path(DEFAULT_FILE)
    return local if local.is_file() else None


def load_config(
    path: str | os.PathLike | None = None, overrides: list[str] | None = None
) -> Config:
    """Read the configuration (see module doc) and apply ``section.key=value`` overrides.

    Raises ConfigError naming the file and key on anything wrong.
    """
    cfg = Config()
    file = find_config_file(path)
    if file is not None:
        try:
            text = file.read_text(encoding="utf-8")
        except OSError as e:
            raise ConfigError(f"cannot read config file {file}: {e.strerror or e}") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"config file {file} is not valid TOML: {e}") from None
        for section, values in data.items():
            if section not in SECTIONS:
                raise ConfigError(
                    f"config file {file}: unknown section [{section}]; "
                    f"known sections: {', '.join(SECTIONS)}"
                )
            if not isinstance(values, dict):
                raise ConfigError(f"config file {file}: {section!r} must be a [section]")
            for key, value in values.items():
                try:
                    cfg.set(f"{section}.{key}", value)
                except ConfigError as e:
                    raise ConfigError(f"config file {file}: {e}") from None
        cfg.path = str(file)
    for item in overrides or []:
        dotted, sep, raw = item.partition("=")
        if not sep:
            raise ConfigError(f"override {item!r} must be section.key=value")
        cfg.set(dotted.strip(), _parse_override_value(raw.strip()))
    for name in SECTIONS:  # ranges, once every value is in
        check = getattr(getattr(cfg, name), "check", None)
        if check is not None:
            check()
    return cfg
