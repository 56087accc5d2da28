"""NMPC solved by FATROP: the multiple-shooting NLP in stage-wise form, solved to convergence.

FATROP (CasADi's ``nlpsol`` plugin ``fatrop``) is an interior-point NLP solver whose linear
algebra is a Riccati recursion over the stages of an optimal-control problem. CasADi hands it
the stage structure when the NLP is written stage by stage (:mod:`.nmpc_stagewise`): variables
``x_0, u_0, x_1, u_1, ..., x_N``, each stage's gap-closing equality ``x_{k+1} - F(x_k, u_k)``
followed by that stage's path constraints, and the option ``structure_detection: auto`` with the
``equality`` hint marking which rows are equalities; from the Jacobian's pattern CasADi then
finds N, the state and control sizes and the path constraints of every stage.

Everything else is :class:`.nmpc.NMPCPlanner`'s: the cost, the bounds, the warm start (the
previous solution shifted by one step; the ID-law rollout on the first step), ``nmpc.max_iter``
and ``nmpc.tol`` (as FATROP's ``max_iter`` and ``tol``), and the fallback when FATROP does not
report success (a point within ``nmpc.constraint_tol`` is still used; otherwise the previous
plan's next control, at most N steps in a row). FATROP's output is switched off.
"""

from __future__ import annotations

from vmcdp_cli.planning.baselines.nmpc_stagewise import StagewiseNMPCPlanner


class FatropNMPCPlanner(StagewiseNMPCPlanner):
    name = "nmpc-fatrop"
    solver_name = "fatrop"
    solver_label = "FATROP"
    gap_sign = 1.0  # FATROP's structure detection looks for +I on x_{k+1}

    def _build_solver(self, ca) -> None:
        st = self.problem.nmpc
        prog = self._stagewise_program(ca)
        opts = {
            "structure_detection": "auto",
            "equality": prog.equality,
            "expand": True,
            "print_time": False,
            "error_on_fail": False,
            "fatrop": {"print_level": 0, "max_iter": int(st.max_iter), "tol": float(st.tol)},
        }
        nlp = {"x": prog.w, "p": prog.p, "f": prog.f, "g": prog.g}
        self.solver = ca.nlpsol("nmpc_fatrop", "fatrop", nlp, opts)
        self.lbg, self.ubg = prog.lbg, prog.ubg
        self.stage_constraints = prog.ng
