"""Biped walking: DCM footstep planner for a constant-height CoM."""
