"""Geometry and mathematics of legvision: no Drake systems here (see ../shared/DESIGN.md)."""
