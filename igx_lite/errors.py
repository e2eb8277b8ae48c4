"""The errors the method raises for what a user can get wrong: one small module that every part imports.

- ``ConfigError``: a configuration value that is not allowed (the message names it and what is allowed).
- ``NonFiniteError``: a reward, loss or gradient that became NaN or infinite (the run is lost; the message says
  where and what to lower).
"""


class ConfigError(ValueError):
    """A configuration value that is not allowed; the message names it."""


class NonFiniteError(FloatingPointError):
    """An intrinsic reward or loss that is NaN or infinite."""
