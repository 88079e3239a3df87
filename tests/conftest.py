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


def interrupt_the_first_batch(monkeypatch):
    """Make the DEM runner's first batch get a Ctrl-C while it runs (as a user would press
    it); returns the runner's own ``simulate``, to put back for the resume."""
    import signal

    import galton.dem.runner as runner

    calls = {"n": 0}
    original = runner.simulate

    def interrupt_after_first(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 1:
            signal.raise_signal(signal.SIGINT)
        return original(*args, **kwargs)

    monkeypatch.setattr(runner, "simulate", interrupt_after_first)
    return original
