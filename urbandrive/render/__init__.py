"""Sensors: the town raster, the bird's-eye view and the front camera."""
