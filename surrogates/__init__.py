"""Polynomial and Kriging response surfaces over coded factors (pure numerics, no I/O)."""
