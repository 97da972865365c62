"""Shipped robot descriptions (``<name>.toml``), read by :func:`common.robot.load_robot`.

A package so that setuptools ships the TOML files (``package-data`` ``"*" = ["*.toml"]``).
"""
