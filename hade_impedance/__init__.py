"""Event-driven identification of the combined ground-robot impedance (Arevalo et al. 2015).

Pure modules (numpy only, no ROS): :mod:`rls` (recursive least squares, U-D and covariance
forms), :mod:`contact_model` (the three regression forms of eqs. 9-11), :mod:`displacement`
(joint positions -> combined displacement delta), :mod:`contact` (the contact detector and the
Fig. 2 state machine), :mod:`identification` (resampling, displacement rate, per-step RLS,
convergence), :mod:`simulator` (the HADE leg and its four grounds), :mod:`offline` (CSV input),
:mod:`cli` (``legged-terrain identify``) and :mod:`reproduce` (the paper's tables and figures).
The ROS adapters live in :mod:`hade_impedance.nodes`.
"""

__all__: list[str] = []
