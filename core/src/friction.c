/* Clutches and brakes (physics.md §1, "friction element"): capacity, the
 * torque while slipping, the torque a stuck element holds, the root
 * functions of the stick/slip switches, and the switching rules. */
#include <math.h>

#include "session.h"

/* Friction capacity: never negative. */
double tvsim__friction_capacity(const tvsim_session *s, int k, double t)
{
    const tvsim__element_def *e = &s->dl.def->elements[s->dl.friction_element[k]];
    double c = tvsim__element_command(s, e, t);
    if (e->role == TVSIM__ROLE_SERVICE_BRAKE) /* the brake system's torque limit */
        c = fmin(c, e->gain * s->sc->vehicle.max_brake_torque);
    return c > 0.0 ? c : 0.0;
}

double tvsim__friction_slip_torque(const tvsim_session *s, int k, double t)
{
    tvsim__friction_state st = s->dl.state[k];
    double cap = tvsim__friction_capacity(s, k, t);
    if (st == TVSIM__FRICTION_SLIP_POS) return cap;
    if (st == TVSIM__FRICTION_SLIP_NEG) return -cap;
    return 0.0;
}

/* Torque T carried by each stuck element (T = -lambda of its row, §1). */
/* Also returns every row's multiplier in lambda (ideal rows first). */
void tvsim__friction_stuck_torques(const tvsim_session *s, const tvsim__eval *ev, double *torque,
                                   double *lambda)
{
    const tvsim__dl_mode *mode = s->dl.current;
    if (!mode) return;
    tvsim__driveline_multipliers(&s->dl, mode, ev->omega_dot, ev->tau, lambda);
    int row = s->sc->driveline.n_rows;
    for (int k = 0; k < s->dl.n_friction; k++)
        torque[k] = s->dl.state[k] == TVSIM__FRICTION_STICK ? -lambda[row++] : 0.0;
}

/* The size of slip speeds at element k, for round-off bands: |c_a w_a| + |c_b w_b|. */
static double slip_scale(const tvsim_session *s, int k, const double *y)
{
    const tvsim__element_def *e = &s->sc->driveline.elements[s->dl.friction_element[k]];
    return fabs(e->c_a * y[s->i_omega + e->link_a]) +
           (e->link_b != TVSIM__GROUND ? fabs(e->c_b * y[s->i_omega + e->link_b]) : 0.0);
}

/* A stuck element holds while |T_c| <= capacity (1 + TVSIM__HOLD_BAND): the
 * break-away root and the switching rule use the same band, so a root found
 * at round-off from it always releases (physics.md §1, "switching"). */
#define TVSIM__HOLD_BAND 1e-9
/* A slipping element's slip root sits this far (relative) past zero, inside
 * the 1e-9 band within which friction_switch takes a slip as zero. */
#define TVSIM__SLIP_BAND 0.5e-9

void tvsim__friction_roots(const tvsim_session *s, double t, const double *y, const double *stuck,
                           double *g)
{
    for (int k = 0; k < s->dl.n_friction; k++) {
        double slip = tvsim__driveline_slip(&s->dl, k, &y[s->i_omega]);
        double cap = tvsim__friction_capacity(s, k, t);
        switch (s->dl.state[k]) {
        case TVSIM__FRICTION_OPEN:
            g[k] = cap - 1e-9;
            break; /* capacity appears */
        case TVSIM__FRICTION_SLIP_POS:
            /* Slip reaches zero, within half the stick band: an element that
             * has just broken away starts at zero slip with zero slip
             * acceleration, and must not see round-off as a root. */
            g[k] = slip + TVSIM__SLIP_BAND * (1.0 + slip_scale(s, k, y));
            break;
        case TVSIM__FRICTION_SLIP_NEG:
            g[k] = -slip + TVSIM__SLIP_BAND * (1.0 + slip_scale(s, k, y));
            break;
        case TVSIM__FRICTION_STICK:
            /* Break-away: positive while it holds, zero when the holding torque
             * reaches the capacity, whichever of the two moves (N*m). */
            g[k] = cap * (1.0 + TVSIM__HOLD_BAND) - fabs(stuck[k]);
            break;
        }
    }
}

void tvsim__friction_own_roots(const tvsim_session *s, int at_root, const int *roots_found,
                               int *own_root)
{
    /* 0: none; else 1 + the element's state when its root was found. */
    for (int k = 0; k < s->dl.n_friction; k++)
        own_root[k] = at_root && roots_found && roots_found[k] ? 1 + (int)s->dl.state[k] : 0;
}

int tvsim__friction_switch(tvsim_session *s, double t, const double *y, const double *stuck,
                           const int *own_root, int *released)
{
    int changed = 0, worst = -1;
    double worst_excess = 0.0;
    for (int k = 0; k < s->dl.n_friction; k++) {
        tvsim__friction_state st = s->dl.state[k], next = st;
        double cap = tvsim__friction_capacity(s, k, t);
        double slip = tvsim__driveline_slip(&s->dl, k, &y[s->i_omega]);
        double scale = slip_scale(s, k, y);
        /* A slipping element's own root is its slip reaching zero. */
        int slip_root = own_root[k] == 1 + TVSIM__FRICTION_SLIP_POS ||
                        own_root[k] == 1 + TVSIM__FRICTION_SLIP_NEG;
        int break_root = own_root[k] == 1 + TVSIM__FRICTION_STICK;
        int at_zero =
            fabs(slip) <= 1e-9 * (1.0 + scale) || (slip_root && fabs(slip) <= 1e-6 * (1.0 + scale));
        if (cap <= 0.0) {
            next = TVSIM__FRICTION_OPEN;
        } else if (st == TVSIM__FRICTION_STICK) {
            /* Break away once the torque needed to hold exceeds the capacity:
             * at its own root |T_c| is the capacity to round-off, either side.
             * Only the element furthest past its capacity is released in one
             * pass: releasing it changes what the others must hold. */
            double excess = fabs(stuck[k]) / cap;
            int exceeds = break_root ? excess >= 1.0 : excess > 1.0 + TVSIM__HOLD_BAND;
            if (exceeds && (worst < 0 || excess > worst_excess)) {
                worst = k;
                worst_excess = excess;
            }
        } else if (at_zero && !released[k]) {
            next = TVSIM__FRICTION_STICK; /* tried; released next pass if it cannot hold */
        } else if (!at_zero) {
            next = slip > 0 ? TVSIM__FRICTION_SLIP_POS : TVSIM__FRICTION_SLIP_NEG;
        } else if (st == TVSIM__FRICTION_OPEN) {
            next = TVSIM__FRICTION_SLIP_POS;
        }
        if (next != st) {
            s->dl.state[k] = next;
            changed = 1;
        }
    }
    if (worst >= 0) {
        /* Slip starts the way the held torque pointed (physics.md §1). */
        s->dl.state[worst] = stuck[worst] > 0 ? TVSIM__FRICTION_SLIP_POS : TVSIM__FRICTION_SLIP_NEG;
        released[worst] = 1;
        changed = 1;
    }
    for (int k = 0; k < s->dl.n_friction; k++)
        if (s->dl.state[k] == TVSIM__FRICTION_STICK)
            s->stuck_sign[k] = stuck[k] > 0 ? 1 : stuck[k] < 0 ? -1 : 0;
    return changed;
}

void tvsim__friction_events(tvsim_session *s, double t, uint32_t stuck_before)
{
    uint32_t mask1 = tvsim__driveline_stuck_mask(&s->dl);
    for (int k = 0; k < s->dl.n_friction; k++) {
        uint32_t bit = (uint32_t)1 << k;
        const char *name = s->sc->driveline.elements[s->dl.friction_element[k]].name;
        if ((mask1 & bit) && !(stuck_before & bit))
            tvsim__session_event(s, t, TVSIM_EVENT_STICK, "%s stuck", name);
        if (!(mask1 & bit) && (stuck_before & bit))
            tvsim__session_event(s, t, TVSIM_EVENT_SLIP, "%s slipping", name);
    }
}

double tvsim__friction_excess(const tvsim_session *s, double t, const double *stuck)
{
    double worst = 0.0;
    for (int k = 0; k < s->dl.n_friction; k++) {
        double cap = tvsim__friction_capacity(s, k, t);
        double tq = s->dl.state[k] == TVSIM__FRICTION_STICK ? stuck[k]
                                                            : tvsim__friction_slip_torque(s, k, t);
        double excess = (fabs(tq) - cap) / fmax(cap, 1e-9);
        if (excess > worst) worst = excess;
    }
    return worst;
}
