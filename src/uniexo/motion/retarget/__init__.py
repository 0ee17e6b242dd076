"""Retargeting source clips to MyoLeg references at 100 Hz (paper Sec. II-A, "Reference motion").

Joint-position sources (BVH, SMPL npz, synthetic): the clip is levelled (a floor plane fitted
under the planted toes: mocap floors tilt, CMU 02_01 by 0.9 deg) and low-passed (8 Hz: raw
marker jitter reads as centimetres of sliding); the legs are rebuilt with MyoLeg's segment
lengths (hip width, thigh, shank, foot: per-segment scaling keeps each segment's direction and
gives 1-2 mm foot residuals where one uniform scale is 3-4x worse); the foot pitch is calibrated
so a flat stance foot is flat in MyoLeg too (CMU ankles sit ~8 cm above the toe in stance,
MyoLeg's talus 4.4 cm); while the source toe is planted the toes target moves exactly as the
source toe does (the rebuilt leg would drag it). Then mink IK on MyoLeg matches the pelvis and
the four foot bodies with every foot collision geom kept above the floor by a QP inequality and
the sole kept level across; the knee flexion comes from the source thigh/shank angle (not from
knee positions, which produce a crouch: paper) and the coupled knee coordinates from the model's
polynomials, both frozen in the QP; a weak knee-position task fixes each leg's free hip
rotation. Body positions are then recomputed by FK so positions and angles agree.
The foot calibration is a rotation toe-up about the lateral axis of the foot's own vertical
plane, whose heading is kept forward (early swing puts the toe behind the ankle: a heading
taken from the foot vector then points backwards and the same rotation turned those frames
toe-down instead, 33 deg off on CMU 02_01's left foot and beyond MyoLeg's ankle range: the IK
twisted the leg and missed the feet by 2-3 cm) and smoothed where the foot stands near vertical (its
direction is noise).
Joint-angle sources (MyoSkeleton): angles used directly, positions from FK.

Modules, one job each: `config` (settings), `geometry` (MyoLeg measures), `cleanup` (levelling,
low-pass, planted toes), `foot` (foot calibration), `targets` (IK targets), `ik` (mink solver),
`clips` (orchestration over clips, files and workers), `progress`.
"""

from uniexo.motion.retarget.clips import retarget_clip, retarget_clips, retarget_files
from uniexo.motion.retarget.config import RetargetConfig

__all__ = ["RetargetConfig", "retarget_clip", "retarget_clips", "retarget_files"]
