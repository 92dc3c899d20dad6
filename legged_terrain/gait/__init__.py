"""Gait adaptation to the ground, used by both robots' graphs (pure core)."""
