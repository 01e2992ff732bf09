import json
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def ref():
    """EvoGym's own measured behaviour (see tests/data/evogym-behaviour.json's "about")."""
    return json.loads((DATA / "evogym-behaviour.json").read_text())
