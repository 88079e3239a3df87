import numpy as np
import pytest

import galton


@pytest.fixture(scope="session")
def reference():
    """The default preset (njit-90) as a Config."""
    return galton.load_config("njit-90")


@pytest.fixture(autouse=True)
def _raise_on_float_errors():
    with np.errstate(all="raise", under="ignore"):
        yield
