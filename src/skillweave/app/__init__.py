"""``skillweave serve``: a local web app for the people the thesis' methods were built for.

Pages: teleoperate the 2-D navigation task with live LfII interventions (ch. 5), answer the visual
node Q&A (ch. 5), label tabletop trajectories for a user type (ch. 4) and scrub a composer trace (ch. 3).
Modules: ``protocol`` (pydantic schemas of every message), ``render`` (frames), ``teleop``, ``qa``,
``labelling``, ``composition`` (the per-page logic, no web code) and ``server`` (FastAPI + websockets).
"""
