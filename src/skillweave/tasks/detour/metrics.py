"""Per-episode measures of a composed detour run (the composer's own: :mod:`skillweave.compose.diagnostics`)."""

from __future__ import annotations

from skillweave.compose.diagnostics import progress_per_activation, wasted_activations

__all__ = ["progress_per_activation", "wasted_activations"]
