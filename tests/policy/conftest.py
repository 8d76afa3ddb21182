"""``kit``: run a test once per TAG policy type."""

import pytest

from .helpers import KITS


@pytest.fixture(params=list(KITS), ids=list(KITS))
def kit(request):
    return KITS[request.param]
