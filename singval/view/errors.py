"""The viewer's exception."""

from __future__ import annotations

from singval.errors import SingvalError

__all__ = ["ViewError"]


class ViewError(SingvalError, ValueError):
    """A path cannot be shown: not a run folder or results database, a damaged file, or the viewer's
    packages (``pip install 'singval[view]'``) are missing."""
