"""Bridges from the bus to real robots: one package per device family."""
