# The paper's controller as written, with its Table 2 gains (design.md §4.4-§4.5): a parameter
# values file for `navig8 fly CASE --params params/paper-table2.yaml` (or `navig8 sim`, or
# `python -m autopilot --params`; the autopilot persists PARAM_SETs into the file it is given,
# so copy it first if you tune over MAVLink).
#
# The project's defaults (params/schema/*.yaml) go beyond the paper where that was measured to
# be better (docs/decisions.md "Lateral stiffness with the EKF" and the NI_LAT_LAW, NI_NN_EN,
# NI_POS_FRAME descriptions); these are the values that undo each of those departures.
# tests/unit/test_acceptance_inprocess.py flies this profile against paper Table 4.
NI_LAT_LAW: 0     # lateral NDI, paper Eq. 28-32 (default 1: INDI lateral law)
NI_NN_EN: 1       # sigma-pi adaptive network on, paper Eq. 33-42 (default 0)
NI_POS_FRAME: 0   # x/y loops inverted in the world frame, as the paper (default 1: heading frame)
NI_ATT_R_P: 2.9   # roll angle P, paper Table 2 (default 8)
NI_ATT_P_P: 2.0   # pitch angle P, paper Table 2 (default 6)
