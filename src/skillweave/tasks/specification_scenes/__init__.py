"""The chapter-4 specification study on the synthetic tabletop (§4.7.1) and the drill workbench (§4.8):
the data randomisations and the reproduction's model settings (``study``), the validity map, interpolation
and editing measurements of a fitted model (``metrics``), Table 4's causal analysis (``causal``) and the
CP-SAT rule envelopes (``rules``). The scenes, simulated users and models themselves are ``specify``'s.
"""
