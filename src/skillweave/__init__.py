"""skillweave: composing diverse robot skills from a few demonstrations.

Parts (thesis "Composing Diverse Policies for Long-Horizon Tasks"):
``compose`` (ch. 3, Eq. 10), ``specify`` (ch. 4) and ``interact`` (ch. 5, LfII).
"""

__version__ = "0.1.0"
