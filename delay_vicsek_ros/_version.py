"""The package version (a leaf module: the bag provenance and the result cache read it)."""
__version__ = "0.1.0"
