"""The gain problem of one UAV: its CasADi model (transcription) and IPOPT solve (program).

One :class:`GainProgram` is built per process (``GainProgram.shared()``); every encounter
enters through the NLP's parameters and bounds, so no solver is rebuilt per problem.

The model (single shooting, hand-written RK4 with the range as the independent variable, on a
cosine-spaced grid from R down to the terminal radius):

- decision variables ``x = [N, b0, b1, c, t_reach, p]``, ``p`` the peak overload (g);
- states: sight angle ``theta`` and time ``t`` of the virtual UAV against its normalised range
  ``rho = r / R`` to the aim point, eqs. (2)-(3) under the law (4)/(8), from ``(theta0, 0)``
  at ``rho = 1``;
- ``t_reach`` is when the virtual UAV reaches the terminal radius ``rho_T * R``
  (theta is singular at r = 0; ``rho_T`` defaults to 0.01): ``t(rho_T) = t_reach``;
- equality constraints eq. (5)/(9) at t0 and eq. (6)/(10) at t_reach;
- ``cos(theta - psi) >= 0.05`` at every node: the virtual UAV closes on its aim point;
- ``|n_k| <= p`` at every grid node, ``p <= max_overload_g`` through the bound on ``p``;
- ``t_reach >= (1 - rho_T) R / V`` (the section-4 bound, with the terminal radius), and
  ``t_reach <= t_reach_max_s`` when given;
- objective ``w_peak*p + w_energy*int(n^2 dt) + w_time*t_reach``.

The model is solved in the frame rotated by -theta0 (theta0 = 0 there): the law is
rotation-covariant, ``c = c_rot - (N - 1)*theta0``, and without the rotation ``c`` and ``N``
are strongly coupled whenever theta0 is large (B's theta0 is near pi), which costs IPOPT
several times the iterations. ``GainSolution.x`` (used for warm starts) is in that frame.
"""

from designer.solver.problem import GainProblem, GainSolution
from designer.solver.program import GainProgram

__all__ = ["GainProblem", "GainProgram", "GainSolution"]
