/* The driveline's external torque elements (physics.md §1): prescribed
 * torques, motors within their torque, power and speed limits, and the
 * torque of slipping clutches and brakes (stuck ones are rows, friction.c). */
#include <math.h>

#include "session.h"

/* Motor torque at the rotor after the torque, power and speed limits (§1). */
static double motor_torque(const tvsim__element_def *e, double command, double rotor_speed)
{
    double tq = command;
    if (tq > e->max_torque) tq = e->max_torque;
    if (tq < -e->max_torque) tq = -e->max_torque;
    double w = fabs(rotor_speed);
    if (w * fabs(tq) > e->max_power) tq = copysign(e->max_power / w, tq);
    /* Taper the motoring torque to zero over the last 2 % below the speed limit. */
    if (tq * rotor_speed > 0.0 && w > 0.98 * e->max_speed) {
        double f = (e->max_speed - w) / (0.02 * e->max_speed);
        tq *= f > 0.0 ? f : 0.0;
    }
    return tq;
}

void tvsim__element_torques(const tvsim_session *s, double t, const double *y, tvsim__eval *ev)
{
    const tvsim__driveline_def *def = &s->sc->driveline;
    const double *omega = &y[s->i_omega];
    int fk = 0;
    for (int e = 0; e < def->n_elements; e++) {
        const tvsim__element_def *el = &def->elements[e];
        double *ta = &ev->tau[el->link_a];
        switch (el->kind) {
        case TVSIM__ELEM_TORQUE: {
            double tq = tvsim__element_command(s, el, t);
            *ta += tq;
            ev->element_torque[e] = tq;
            ev->p_work += tq * omega[el->link_a];
            break;
        }
        case TVSIM__ELEM_MOTOR: {
            double cmd = tvsim__element_command(s, el, t);
            double rotor = el->ratio * omega[el->link_a];
            double tq = motor_torque(el, cmd, rotor);
            *ta += el->ratio * tq;
            ev->element_torque[e] = tq;
            ev->p_work += el->ratio * tq * omega[el->link_a];
            /* The battery supplies the motor power plus its losses (§4.4, §4.5 eq. 15). */
            const tvsim__motor_def *md = el->losses == 1   ? &s->sc->vehicle.motor
                                         : el->losses == 2 ? &s->sc->vehicle.control_motor
                                                           : NULL;
            double loss = md ? tvsim__motor_loss(md, tq, rotor) : 0.0;
            ev->p_motor_loss += loss;
            ev->p_battery += tq * rotor + loss;
            break;
        }
        case TVSIM__ELEM_FRICTION: {
            /* Slipping: T = capacity * sign(s); link a gets -c_a T, link b +c_b T (§1). */
            double tq = tvsim__friction_slip_torque(s, fk, t);
            if (s->dl.state[fk] != TVSIM__FRICTION_STICK) {
                *ta -= el->c_a * tq;
                if (el->link_b != TVSIM__GROUND) ev->tau[el->link_b] += el->c_b * tq;
                ev->p_dissipated += tq * tvsim__driveline_slip(&s->dl, fk, omega);
            }
            ev->element_torque[e] = tq;
            fk++;
            break;
        }
        }
    }
}
