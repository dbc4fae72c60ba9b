"""Where the project's configuration lives, for the core's tests."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
WM_SCENE = ROOT / "config" / "scenes" / "mosar_demonstrator.yaml"
MAR_SCENE = ROOT / "config" / "scenes" / "mirror_telescope.yaml"
