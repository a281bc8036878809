"""The root exception of the project, re-exported for the CLI; it is defined in bus.errors, the lowest layer."""

from bus.errors import ConfigError, GeobdiError

__all__ = ["ConfigError", "GeobdiError"]
