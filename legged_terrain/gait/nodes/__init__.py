"""The gait adapter node and its message conversions."""
