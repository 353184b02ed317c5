"""Closed-loop simulation of the generated controllers against PyBullet."""
