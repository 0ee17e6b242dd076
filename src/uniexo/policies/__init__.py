"""Policies: the exoskeleton controller pi_e (the human policies live beside it as they are built)."""
