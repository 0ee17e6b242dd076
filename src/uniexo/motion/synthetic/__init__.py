"""The embedded default motion set: a deterministic procedural gait generator.

Walk, turn, backward walk and run clips plus quiet standing, as SMPL-layout joint positions
((T, 24, 3), metres, z-up, 100 Hz), the way AMASS-derived clips arrive. Built on normative gait
kinematics (see `normative`), a footstep plan with planted stance feet (see `locomotion`) and an
SMPL-proportioned body (see `body`). For env tests and benchmarks that need a MyoLeg reference
without retargeting, `reference.synthetic_clip` builds one straight from joint-angle curves.
"""

from uniexo.motion.synthetic.config import SyntheticConfig
from uniexo.motion.synthetic.generate import generate_clip, generate_clips

__all__ = ["SyntheticConfig", "generate_clip", "generate_clips"]
