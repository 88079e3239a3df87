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
