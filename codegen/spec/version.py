"""The generator's version, written into every header (a module of its own so that it
imports the same way whether ``codegen`` resolves as a regular or a namespace package)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
