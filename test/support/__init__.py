"""Helpers shared by the tests (run as modules or imported)."""
