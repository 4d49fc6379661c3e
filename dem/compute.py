"""Base class for compute objects (after freud): ``compute()`` returns self,
and results are properties that refuse to be read before they exist."""
from __future__ import annotations


class NotComputedError(AttributeError):
    """A result was read before ``compute()`` produced it."""


class Compute:
    """Mixin: results live in ``self._results`` once :meth:`compute` has run."""

    _results: dict | None = None

    def _result(self, name: str):
        if self._results is None:
            raise NotComputedError(f"{type(self).__name__}.{name} is not available: call compute() first")
        return self._results[name]


def result(name: str, doc: str) -> property:
    """A read-only property backed by ``self._results[name]``."""
    return property(lambda self: self._result(name), doc=doc)
