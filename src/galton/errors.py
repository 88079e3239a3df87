"""The one error type a user sees: a bad key, its value and the reason."""


class ConfigError(ValueError):
    """Bad user input, reported on one line as ``key = value: reason``.

    Parameters
    ----------
    key : str
        Dotted name of the offending setting, e.g. ``"board.pin_diameter"``.
    value : object
        The value as the user gave it (None for a key that should not be there).
    reason : str
        Why it is refused, in words a user can act on.
    """

    def __init__(self, key, value, reason):
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"{key}: {reason}" if value is None else f"{key} = {value!r}: {reason}")


def cut_short_by_ctrl_c(exc):
    """Whether ``exc`` is a Ctrl-C that Python's machinery wrapped in another error.

    A KeyboardInterrupt raised while a class is made (a dataclass field's ``__set_name__``
    while Zarr loads, Python 3.11) reaches the caller as a RuntimeError caused by it: it is
    still the user's Ctrl-C, to be said on one line, not a failure with a traceback."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
