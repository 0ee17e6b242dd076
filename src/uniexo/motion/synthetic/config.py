"""Parameters of the synthetic motion set (params.yaml `data.synthetic`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.errors import InputError
from uniexo.motion.skills import ALL_LABELS

# Stance fraction per gait skill from normative data (sources in `uniexo.motion.synthetic.normative`):
# walking 60 % at free speed (Perry & Burnfield 2010: 60-62 %; shorter when faster, see `generate`),
# turning as walking, backward walking 60-65 % (Winter et al. 1989, Grasso et al. 1998), running ~40 %
# (Novacheck 1998: 39 % at 3.2 m/s).
NORMATIVE_DUTY_FACTOR = {"walk": 0.60, "turn": 0.60, "backward": 0.63, "run": 0.40}

WHERE = "params.yaml"
PREFIX = "data.synthetic"


@dataclass
class SyntheticConfig:
    """How many clips of each skill to generate and the ranges their parameters are drawn from.

    Every range is (low, high), drawn uniformly per clip. Speeds in m/s, lengths in m, angles in
    degrees. `duty_factor` is the stance fraction of the gait cycle per gait skill. Defaults and
    speeds come from normative gait literature (sources in `normative`), never from the paper's
    results: its 53 / 45 / 51 % stance is the unified policy's outcome, an evaluation reference.
    """

    # the paper profile's counts: the train/validation/test split leaves Table I's 428/144/108/147 training clips
    # (params.yaml says why these numbers); the smoke profile generates a handful
    clips_per_skill: dict[str, int] = field(
        default_factory=lambda: {"walk": 524, "turn": 176, "backward": 132, "run": 179, "stand": 20}
    )
    clip_seconds: tuple[float, float] = (4.0, 6.0)  # walk, backward and run clips
    turn_clip_seconds: tuple[float, float] = (5.5, 8.0)  # lengthened where the turn needs it
    stand_clip_seconds: tuple[float, float] = (3.0, 5.0)
    # overrides the three above per skill: lengths matching Table I's minutes per skill
    clip_seconds_by_skill: dict[str, tuple[float, float]] = field(
        default_factory=lambda: {
            "walk": (3.9, 6.3),
            "backward": (4.1, 6.5),
            "run": (3.4, 5.4),
            "turn": (5.5, 8.0),
            "stand": (4.0, 6.0),
        }
    )
    fps: float = 100.0
    walk_speed: tuple[float, float] = (0.8, 1.8)  # slow to fast about the free 1.37 m/s (Perry & Burnfield 2010)
    backward_speed: tuple[float, float] = (0.5, 1.0)  # self-selected ~0.75 m/s (Laufer 2005)
    run_speed: tuple[float, float] = (2.2, 3.5)  # Cavanagh & Kram 1989's range, Novacheck's 3.2 m/s run within it
    turn_speed: tuple[float, float] = (0.7, 1.4)
    turn_angle_deg: tuple[float, float] = (45.0, 180.0)
    turn_radius: tuple[float, float] = (0.8, 3.0)
    turn_left_fraction: float = 0.5
    duty_factor: dict[str, float] = field(default_factory=lambda: dict(NORMATIVE_DUTY_FACTOR))
    duty_jitter: float = 0.01  # +- uniform per clip
    cadence_jitter: float = 0.04  # +- relative, per clip, about the speed law
    height: tuple[float, float] = (1.55, 1.90)
    leg_scale: tuple[float, float] = (0.96, 1.04)  # leg length relative to height-proportional
    step_width: tuple[float, float] = (0.09, 0.15)  # between ankle joints, walking (running uses 0.6x)
    stance_width: tuple[float, float] = (0.16, 0.26)  # between ankle joints, standing
    toe_out_deg: tuple[float, float] = (3.0, 10.0)
    path_drift_deg_per_m: float = 1.0  # max |curvature| of the "straight" clips
    start_radius: float = 3.0  # start positions are uniform in a disc of this radius (m)
    stand_sway: float = 0.006  # rms antero-posterior pelvis sway while standing (m)

    def seconds_range(self, skill: str) -> tuple[float, float]:
        """The clip-length range drawn for `skill`."""
        if skill in self.clip_seconds_by_skill:
            return tuple(self.clip_seconds_by_skill[skill])
        return {"turn": self.turn_clip_seconds, "stand": self.stand_clip_seconds}.get(skill, self.clip_seconds)

    def validate(self) -> "SyntheticConfig":
        """Raise InputError naming the params key for anything the generator cannot use."""
        for skill, count in self.clips_per_skill.items():
            if skill not in ALL_LABELS:
                _fail("clips_per_skill", f"unknown skill {skill!r}; expected some of {ALL_LABELS}")
            if not isinstance(count, int) or count < 0:
                _fail(f"clips_per_skill.{skill}", f"must be a non-negative integer, got {count!r}")
        for name in (
            "clip_seconds",
            "turn_clip_seconds",
            "stand_clip_seconds",
            "walk_speed",
            "backward_speed",
            "run_speed",
            "turn_speed",
            "turn_radius",
            "height",
            "leg_scale",
            "step_width",
            "stance_width",
        ):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi):
                _fail(name, f"must be a range 0 < low <= high, got {(lo, hi)}")
        for name in ("turn_angle_deg", "toe_out_deg"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi <= 360):
                _fail(name, f"must be a range 0 <= low <= high <= 360, got {(lo, hi)}")
        for skill, (lo, hi) in self.clip_seconds_by_skill.items():
            if skill not in ALL_LABELS:
                _fail("clip_seconds_by_skill", f"unknown skill {skill!r}; expected some of {ALL_LABELS}")
            if not (0 < lo <= hi):
                _fail(f"clip_seconds_by_skill.{skill}", f"must be a range 0 < low <= high, got {(lo, hi)}")
        for skill in ALL_LABELS:
            lo = self.seconds_range(skill)[0]
            if lo < 1.0:
                _fail("clip_seconds", f"{skill} clips must be at least 1 s long, got {lo}")
        if self.seconds_range("turn")[0] < 3.0:
            _fail(
                "turn_clip_seconds",
                f"turn clips need at least 3 s (straight lead-in, arc, lead-out), got {self.seconds_range('turn')}",
            )
        if not 10 <= self.fps <= 1000:
            _fail("fps", f"must be within 10..1000 Hz, got {self.fps}")
        for skill in ("walk", "turn", "backward", "run"):
            if skill not in self.duty_factor:
                _fail("duty_factor", f"missing the stance fraction for {skill!r}")
        for skill, duty in self.duty_factor.items():
            if skill not in ("walk", "turn", "backward", "run"):
                _fail("duty_factor", f"unknown gait skill {skill!r}")
            hi = 0.495 if skill == "run" else 0.75
            lo = 0.25 if skill == "run" else 0.505
            if not lo <= duty <= hi:
                kind = "running needs a flight phase" if skill == "run" else "walking needs double support"
                _fail(f"duty_factor.{skill}", f"{kind}: expected {lo}..{hi}, got {duty}")
        if not 0 <= self.duty_jitter <= 0.03:
            _fail("duty_jitter", f"must be within 0..0.03, got {self.duty_jitter}")
        if not 0 <= self.cadence_jitter <= 0.2:
            _fail("cadence_jitter", f"must be within 0..0.2, got {self.cadence_jitter}")
        if not 0 <= self.turn_left_fraction <= 1:
            _fail("turn_left_fraction", f"must be within 0..1, got {self.turn_left_fraction}")
        if self.start_radius < 0 or self.stand_sway < 0 or self.path_drift_deg_per_m < 0:
            _fail("start_radius", "start_radius, stand_sway and path_drift_deg_per_m must be >= 0")
        return self


def _fail(name: str, problem: str) -> None:
    raise InputError(WHERE, problem, field=f"{PREFIX}.{name}")
