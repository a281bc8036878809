"""Where the project's own data lives: the default cell config and the recordings folder."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
DEFAULT_CELL_CONFIG = CONFIGS / "cell.toml"
RECORDINGS = ROOT / "recordings"
