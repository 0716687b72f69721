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
        c = fmin(c, e->gain * s->sc.vehicle.max_brake_torque);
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
    int row = s->sc.driveline.n_rows;
    for (int k = 0; k < s->dl.n_friction; k++)
        torque[k] = s->dl.state[k] == TVSIM__FRICTION_STICK ? -lambda[row++] : 0.0;
}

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
            g[k] = slip;
            break; /* slip reaches zero */
        case TVSIM__FRICTION_SLIP_NEG:
            g[k] = -slip;
            break;
        case TVSIM__FRICTION_STICK:
            g[k] = cap - fabs(stuck[k]);
            break; /* break-away */
        }
    }
}

void tvsim__friction_slip_roots(const tvsim_session *s, int at_root, const int *roots_found,
                                int *slip_root)
{
    /* A root of a slipping element is its slip reaching zero (friction_roots). */
    for (int k = 0; k < s->dl.n_friction; k++)
        slip_root[k] = at_root && roots_found && roots_found[k] &&
                       (s->dl.state[k] == TVSIM__FRICTION_SLIP_POS ||
                        s->dl.state[k] == TVSIM__FRICTION_SLIP_NEG);
}

int tvsim__friction_switch(tvsim_session *s, double t, const double *y, const double *stuck,
                           const int *slip_root, int *released)
{
    int changed = 0;
    for (int k = 0; k < s->dl.n_friction; k++) {
        tvsim__friction_state st = s->dl.state[k], next = st;
        double cap = tvsim__friction_capacity(s, k, t);
        const tvsim__element_def *e = &s->sc.driveline.elements[s->dl.friction_element[k]];
        double slip = tvsim__driveline_slip(&s->dl, k, &y[s->i_omega]);
        double scale =
            fabs(e->c_a * y[s->i_omega + e->link_a]) +
            (e->link_b != TVSIM__GROUND ? fabs(e->c_b * y[s->i_omega + e->link_b]) : 0.0);
        int at_zero = fabs(slip) <= 1e-9 * (1.0 + scale) ||
                      (slip_root[k] && fabs(slip) <= 1e-6 * (1.0 + scale));
        if (cap <= 0.0) {
            next = TVSIM__FRICTION_OPEN;
        } else if (st == TVSIM__FRICTION_STICK) {
            /* Break away once the torque needed to hold exceeds the capacity. */
            if (fabs(stuck[k]) > cap * (1.0 + 1e-9)) {
                next = stuck[k] > 0 ? TVSIM__FRICTION_SLIP_POS : TVSIM__FRICTION_SLIP_NEG;
                released[k] = 1;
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
        const char *name = s->sc.driveline.elements[s->dl.friction_element[k]].name;
        if ((mask1 & bit) && !(stuck_before & bit))
            tvsim__session_event(s, t, TVSIM_EVENT_STICK, "%s stuck", name);
        if (!(mask1 & bit) && (stuck_before & bit))
            tvsim__session_event(s, t, TVSIM_EVENT_SLIP, "%s slipping", name);
    }
}
