"""Scenarios shipped with the package (TOML), loadable by name."""
