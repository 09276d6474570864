"""Chapter 4: specifications of user types from demonstrations.

Modules: ``bezier`` (z_θ ↔ point sequences), ``model`` (specification model, Eq. 11: fit / predict /
sample / edit / save / load), ``causal`` (Eq. 12-13 on a surrogate, permutation tests), ``queries``
(paths that isolate one item, for the user to label), ``irl``
(MaxEnt-IRL baseline), ``rules`` (Eq. 14 envelopes with CP-SAT, cost map, planning). The synthetic
data of the thesis live in ``scenes`` (tabletop renderer + symbols), ``demonstrators`` (careful /
normal / aggressive users), ``tabletop`` (the §4.7.1 splits) and ``workbench`` (the drill task).
"""
