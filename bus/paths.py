"""Where the project's own data lives: the configs folder, the default cell config and the recordings folder."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
DEFAULT_CELL_CONFIG = CONFIGS / "cell.toml"
RECORDINGS = ROOT / "recordings"


def unused_path(path: Path) -> Path:
    """`path`, or `<stem>-2<suffix>`, `-3`, ... beside it: the first that does not exist yet.

    Default recording names carry the time to the second; two runs in one second must not collide.
    """
    candidate, n = path, 1
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}-{n}{path.suffix}")
    return candidate
