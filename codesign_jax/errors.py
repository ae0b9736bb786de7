"""Exception hierarchy: every error the package raises on bad input is a ``CodesignError``."""

from __future__ import annotations


class CodesignError(ValueError):
    """Base class of the package's input errors (a ``ValueError``)."""


class URDFError(CodesignError):
    """A URDF file or string that cannot be read as a kinematic tree."""


class ModelError(CodesignError):
    """A model, a name in it, or a configuration that does not match it."""


class DesignError(CodesignError):
    """A design space or design vector that is not valid."""


class ConfigError(CodesignError):
    """A configuration file (TOML) with an unknown key or a bad value."""
