"""The one base class for errors the user caused (a bad config, a missing file, a policy that does not
fit the env, a run that diverged): Rust shows their message as is and exits non-zero, without a
traceback. Every other exception is a bug and is shown with its traceback."""

from __future__ import annotations


class UserError(Exception):
    """Something the user can fix; the message says what and where."""


class InputError(UserError, ValueError):
    """Bad input that the project's own checks found (an option, a config value, a file's contents).
    A ValueError, so callers that catch ValueError keep working; a ValueError raised anywhere else
    (a library, an internal consistency check) is a bug and keeps its traceback."""
