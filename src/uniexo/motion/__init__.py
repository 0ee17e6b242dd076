"""Motion data: source clips, retargeting to MyoLeg, transition sequences."""
