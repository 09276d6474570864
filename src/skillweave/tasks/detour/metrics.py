"""Per-episode measures of a composed run (any :class:`~skillweave.compose.Trace` and goal scorer; used on the
detour and on KeyDoor). The measures themselves are the composer's own: :mod:`skillweave.compose.diagnostics`."""

from __future__ import annotations

from skillweave.compose.diagnostics import progress_per_activation, repeated_stalls, wasted_activations

__all__ = ["progress_per_activation", "repeated_stalls", "wasted_activations"]
