"""The starting states of the paper's cases A and B, `(u1, v1, u2, v2)` at τ = 0: the one home of
the defaults that the commands and analyses start from.

`CASE_STATE` is the state of the orbit figures and the frequency sweeps (case A: Fig. 121's;
case B: Fig. 12's, docs/paper-notes.md); `ORBIT_OMEGA` the frequency of those orbit figures;
`PERIODIC_B_OMEGA` and `PERIODIC_B_STATE` a point on case B's stable period-1 orbit, where the
Floquet analysis and the orbit-curve searches start for case B.
"""

CASE_STATE = {"A": (0.55, 0.22, 1.1, -1.1), "B": (0.99, 0.88, 1.1, 0.0)}
ORBIT_OMEGA = {"A": 1.15, "B": 1.125}
PERIODIC_B_OMEGA = 1.09
PERIODIC_B_STATE = (0.20, 0.98, 0.56, 0.045)
