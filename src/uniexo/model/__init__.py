"""MuJoCo models: MyoLeg from myo-sim and the hip exoskeleton composed onto it."""
