from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
MOCAP_ROOT = PROJECT_ROOT.parent / "shared" / "mocap"
DATA_DIR = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def mocap_root() -> Path:
    if not (MOCAP_ROOT / "cmu").is_dir():
        pytest.fail(f"real motion capture expected at {MOCAP_ROOT} (../shared/mocap beside the checkout)")
    return MOCAP_ROOT
