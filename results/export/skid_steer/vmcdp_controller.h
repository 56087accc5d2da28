/* vmcdp_controller.h: id-vmc-vi controller exported by vmcdp from the config "skid_steer".
 * Generated; do not edit (re-export instead). C99, math.h only, no allocation, no mutable globals:
 * all that changes between calls lives in the caller-owned vmcdp_state.
 *
 * Sizes: n = 3 states, m = 2 controls, p = 1 parameters, k = 2 planning coordinates
 * (state components [0, 1]), 100 PCP nodes.
 *
 * Calls
 * -----
 * void vmcdp_init(vmcdp_state *s);
 *     Once, before the first step: the parameter estimate takes the config's initial estimate and the
 *     value function's warm start is cleared. vmcdp_reset(s) clears the warm start only.
 * int vmcdp_step(vmcdp_state *s, const double x[VMCDP_N], const double command[VMCDP_K], double u[VMCDP_M]);
 *     One planning step (eq. 11-18) from the measured state x toward the command (planning coordinates):
 *     writes the control u and returns
 *       VMCDP_OK (0)          u steers toward the chosen node s->best (a PCP node; for id-vi a grid node, or
 *                             VMCDP_KN for the command itself), state-to-reach s->target;
 *       VMCDP_FALLBACK (1)    no PCP node was feasible: u is the constraint-safe fallback's control
 *                             (s->fallback says which kind, 1..4 = id-law to command, id-law to node,
 *                             action set, hold);
 *       VMCDP_DEGENERATE (2)  the VMC line had zero length: u is the ID law toward the command;
 *       VMCDP_NO_SAFE_CONTROL (-1)  every admissible control's nominal step crosses a constraint
 *                             (s->crossed[c] != 0 for those crossed); u is zero and must not be applied.
 *     Also set: s->reference (the VMC reference state), s->sweeps, s->converged, s->lookahead_steps;
 *     vmcdp_pcp_of(s) gives the chosen PCP value.
 * int vmcdp_observe(vmcdp_state *s, const double x[VMCDP_N], const double u[VMCDP_M],
 *                   const double x_next[VMCDP_N]);
 *     After the plant's step: one guarded eq. 40 update of s->theta from the prediction error of the
 *     nominal model (x: the state u was computed at, u: the control applied, x_next: the measured
 *     state). Returns VMCDP_ACCEPTED (0) or why the update was refused (the estimate is kept):
 *     1 non-finite, 2 below a bound, 3 above a bound, 4 not physically admissible.
 *
 * Constraints, in the config's order:
 *   crossed[0]: O1
 *   crossed[1]: O2
 */
#ifndef VMCDP_CONTROLLER_H
#define VMCDP_CONTROLLER_H

#define VMCDP_N 3
#define VMCDP_M 2
#define VMCDP_P 1
#define VMCDP_P_ARR 1
#define VMCDP_K 2
#define VMCDP_KN 100
#define VMCDP_CORNERS 4
#define VMCDP_NCONS 2
#define VMCDP_NCONS_ARR 2
#define VMCDP_ADAPTATION 1

#define VMCDP_OK 0
#define VMCDP_FALLBACK 1
#define VMCDP_DEGENERATE 2
#define VMCDP_NO_SAFE_CONTROL (-1)
#define VMCDP_FALLBACK_NONE 0
#define VMCDP_FALLBACK_COMMAND 1
#define VMCDP_FALLBACK_NODE 2
#define VMCDP_FALLBACK_ACTION 3
#define VMCDP_FALLBACK_HOLD 4
#define VMCDP_ACCEPTED 0
#define VMCDP_REJECT_NONFINITE 1
#define VMCDP_REJECT_BELOW 2
#define VMCDP_REJECT_ABOVE 3
#define VMCDP_REJECT_PHYSICAL 4

typedef struct vmcdp_state {
    double theta[VMCDP_P_ARR];
    double value[VMCDP_KN];
    int has_value;
    int best;
    int sweeps;
    int converged;
    int lookahead_steps;
    int fallback;
    int rejected;
    double progress;
    double target[VMCDP_K];
    double reference[VMCDP_K];
    int crossed[VMCDP_NCONS_ARR];
    double points[VMCDP_KN][VMCDP_K];
    double next_value[VMCDP_KN];
    double score[VMCDP_KN];
    double bound[VMCDP_KN];
    int steps[VMCDP_KN];
    int order[VMCDP_KN];
    int order_tmp[VMCDP_KN];
    double cost[VMCDP_KN];
    double w1[VMCDP_KN];
    int j0[VMCDP_KN];
    int status[VMCDP_KN];
} vmcdp_state;

void vmcdp_init(vmcdp_state *s);
void vmcdp_reset(vmcdp_state *s);
int vmcdp_step(vmcdp_state *s, const double x[VMCDP_N], const double command[VMCDP_K], double u[VMCDP_M]);
int vmcdp_observe(vmcdp_state *s, const double x[VMCDP_N], const double u[VMCDP_M], const double x_next[VMCDP_N]);
double vmcdp_pcp_of(const vmcdp_state *s);
unsigned long vmcdp_state_size(void);

#endif
