/* Inputs: what each signal reads at t (its time table, a driver's or
 * controller's command, or a caller's live override), and the torque
 * commands the driveline's elements take from them (physics.md §1, [K]). */
#include "session.h"

double tvsim__signal(const tvsim_session *s, int signal, double t)
{
    if (signal < 0) return 1.0;
    const tvsim__inputs *in = &s->in;
    /* The controller drives its actuators; a caller's live steer overrides a driver model. */
    if (in->auto_on[signal] && !(signal == TVSIM__SIG_STEER && in->overridden[signal]))
        return in->auto_value[signal];
    if (in->overridden[signal]) return in->override_value[signal];
    if (in->table_valid && in->table_t == t) return in->table_value[signal];
    return tvsim__table_eval(&s->sc->signals[signal].table, t);
}

void tvsim__signals_at(tvsim_session *s, double t)
{
    tvsim__inputs *in = &s->in;
    /* Tables do not change during a session, so a value is valid while t is. */
    for (int i = 0; i < s->sc->n_signals; i++)
        in->table_value[i] =
            tvsim__table_eval_cursor(&s->sc->signals[i].table, t, &in->table_cursor[i]);
    in->table_t = t;
    in->table_valid = 1;
}

/* The driver's drive command for one drive motor: drive_torque plus throttle
 * times the motors' summed torque limit, shared by k_F, k_Fl, k_Rl for
 * in-wheel motors ([K] eqs. 16-19). */
static double drive_command(const tvsim_session *s, const tvsim__element_def *e, double t)
{
    int in_wheel = e->wheel >= 0;
    double limit = in_wheel ? 4.0 * e->max_torque : e->max_torque;
    double total = tvsim__signal(s, TVSIM__SIG_DRIVE_TORQUE, t) +
                   tvsim__signal(s, TVSIM__SIG_THROTTLE, t) * limit + s->ctrl.speed_torque;
    if (!in_wheel) return total;
    double kf = tvsim__signal(s, TVSIM__SIG_K_F, t);
    double kfl = tvsim__signal(s, TVSIM__SIG_K_FL, t), krl = tvsim__signal(s, TVSIM__SIG_K_RL, t);
    static const int front[4] = {1, 1, 0, 0}, left[4] = {1, 0, 1, 0};
    double axle = front[e->wheel] ? kf : 1.0 - kf;
    double kl = front[e->wheel] ? kfl : krl;
    /* The yaw controller's torque difference on top, not through k ([K]: k_l is
     * singular as the total torque goes to zero, physics.md §5). */
    double dT = s->ctrl.ctrl_dT[front[e->wheel] ? 0 : 1];
    return total * axle * (left[e->wheel] ? kl : 1.0 - kl) + (left[e->wheel] ? -0.5 : 0.5) * dT;
}

double tvsim__element_command(const tvsim_session *s, const tvsim__element_def *e, double t)
{
    if (e->role == TVSIM__ROLE_DRIVE && s->sc->mode == TVSIM__MODE_VEHICLE)
        return drive_command(s, e, t);
    return e->gain * tvsim__signal(s, e->signal, t);
}
