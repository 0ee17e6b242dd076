# uniexo pipeline parameters: one section per DVC stage.
# A value written {smoke: A, paper: B} takes the active profile's value; switch every stage with
#   dvc exp run -S profile=paper
# Paper values cite the paper (../shared/paper) where they come from it.
profile: smoke
seed: 0

data:
  source: synthetic          # or a folder of real clips (BVH / SMPL .npz / MyoSkeleton .npz) with a MANIFEST.tsv
  manifest: MANIFEST.tsv
  on_bad_clip: error         # error | skip (skipped clips are listed in artifacts/data/skipped.csv)
  test_fraction: 0.1         # paper Table I: ~9:1 train:test per skill
  synthetic: {}

retarget:
  workers: 2
  on_bad_clip: error
  ik: {}

stitch:
  num_sequences: {smoke: 3, paper: 600}   # paper Table I: 600 transition sequences
  clips_min: 2
  clips_max: 4
  stand_seconds: 1.5                       # paper Sec. III-D
  blend_seconds: 0.5
  max_junction_jump_m: 0.01                # paper: pelvis continuous to within 1 cm
