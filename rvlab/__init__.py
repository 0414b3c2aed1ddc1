"""rvlab: a terminal lab for autonomous robot skill learning."""

__version__ = "0.1.0"
