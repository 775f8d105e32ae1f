"""The one base class for errors the user caused (a bad config, a missing file, a policy that does not
fit the env, a run that diverged): Rust shows their message as is and exits non-zero, without a
traceback. Every other exception is a bug and is shown with its traceback."""

from __future__ import annotations


class UserError(Exception):
    """Something the user can fix; the message says what and where."""
