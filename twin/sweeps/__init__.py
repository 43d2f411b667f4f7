"""Sweep specs shipped with the package."""
