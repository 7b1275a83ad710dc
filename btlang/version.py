"""The release: one place for the version every file and report names."""

__version__ = "0.1.0"
