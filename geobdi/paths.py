"""Where the project's own data lives, re-exported for the CLI; defined in bus.paths, below every domain package."""

from bus.paths import CONFIGS, DEFAULT_CELL_CONFIG, RECORDINGS, ROOT, unused_path

__all__ = ["CONFIGS", "DEFAULT_CELL_CONFIG", "RECORDINGS", "ROOT", "unused_path"]
