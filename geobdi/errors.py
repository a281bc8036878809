"""The one root exception of the project; each package derives its own errors from it."""


class GeobdiError(Exception):
    """Root of every error geobdi raises on purpose; its message is meant for the user."""


class ConfigError(GeobdiError):
    """A configuration value is missing or wrong; names the file and the key path."""

    def __init__(self, path: str, key: str, problem: str) -> None:
        self.path = path
        self.key = key
        self.problem = problem
        where = f"{path}: {key}" if key else path
        super().__init__(f"{where}: {problem}")
