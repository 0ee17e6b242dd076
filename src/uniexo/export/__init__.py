"""Export of the exoskeleton controller to a device bundle, its registry entry, HIL replay and flashing."""
