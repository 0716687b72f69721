/* Output channels: their names and units per scenario (design.md), and each
 * channel's value from the right-hand side's quantities at one (t, y). */
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fastmath.h"
#include "session.h"

static const char *const wheel_tag[4] = {"fl", "fr", "rl", "rr"};

static int add_channel(tvsim_session *s, const char *name, const char *unit, int source, int index)
{
    if (s->n_channels >= TVSIM__MAX_CHANNELS) return -1;
    tvsim__channel *c = &s->channels[s->n_channels++];
    snprintf(c->name, sizeof c->name, "%s", name);
    c->unit = unit;
    c->source = source;
    c->index = index;
    c->interp = source == TVSIM__CH_TIME        ? TVSIM__INTERP_TIME
                : source == TVSIM__CH_SATURATED ? TVSIM__INTERP_HELD
                : source == TVSIM__CH_YAW_RATE || source == TVSIM__CH_BETA ||
                        source == TVSIM__CH_OMEGA_WHEEL
                    ? TVSIM__INTERP_TIGHT
                    : TVSIM__INTERP_SMOOTH;
    return 0;
}

/* Channel name of an element: brake_tv, brake_fl, motor_main, motor_fl, ... */
static void element_channel_name(const tvsim__element_def *e, char *out, size_t size)
{
    if (e->channel[0]) {
        snprintf(out, size, "%s", e->channel);
        return;
    }
    switch (e->role) {
    case TVSIM__ROLE_SERVICE_BRAKE:
        snprintf(out, size, "brake_%s", wheel_tag[e->wheel]);
        break;
    case TVSIM__ROLE_DRIVE:
        if (e->wheel >= 0)
            snprintf(out, size, "motor_%s", wheel_tag[e->wheel]);
        else if (e->kind == TVSIM__ELEM_TORQUE)
            snprintf(out, size, "input_torque"); /* the rig's input on the case */
        else
            snprintf(out, size, "motor_%s", e->name);
        break;
    case TVSIM__ROLE_LOAD:
        snprintf(out, size, "load_%s", e->name);
        break;
    default: {
        /* Custom elements: <kind>_<name>, unless the name already says its kind. */
        const char *kind = e->kind == TVSIM__ELEM_FRICTION
                               ? (e->link_b == TVSIM__GROUND ? "brake" : "clutch")
                           : e->kind == TVSIM__ELEM_MOTOR ? "motor"
                                                          : "torque";
        static const char *const words[] = {"clutch_", "brake_", "motor_", "torque_"};
        for (size_t w = 0; w < 4; w++)
            if (strncmp(e->name, words[w], strlen(words[w])) == 0) {
                snprintf(out, size, "%s", e->name);
                return;
            }
        snprintf(out, size, "%s_%s", kind, e->name);
    }
    }
}

/* Where channel ch's value already is, as in tvsim_session.out_copies, or
 * INT_MIN when it is computed (the switch of tvsim__outputs_eval). */
static int copy_source(const tvsim_session *s, const tvsim__channel *ch)
{
#define EV(field)       ((int)offsetof(tvsim__eval, field))
#define EV_AT(field, i) ((int)(offsetof(tvsim__eval, field) + sizeof(double) * (size_t)(i)))
#define Y(i)            (-1 - (i))
    const int two_track =
        s->sc->mode == TVSIM__MODE_VEHICLE && s->sc->body == TVSIM__BODY_TWO_TRACK;
    const int i = ch->index;
    switch (ch->source) {
    case TVSIM__CH_X:
        return Y(s->i_body + 0);
    case TVSIM__CH_Y:
        return Y(s->i_body + 1);
    case TVSIM__CH_PSI:
        return Y(s->i_body + 2);
    case TVSIM__CH_VX:
        return two_track ? Y(s->i_body + 3) : INT_MIN;
    case TVSIM__CH_VY:
        return two_track ? Y(s->i_body + 4) : INT_MIN;
    case TVSIM__CH_YAW_RATE:
        return two_track ? Y(s->i_body + 5) : INT_MIN;
    case TVSIM__CH_YAW_RATE_REF:
        return EV(yaw_rate_ref);
    case TVSIM__CH_AX:
        return EV(ax);
    case TVSIM__CH_AY:
        return EV(ay);
    case TVSIM__CH_OMEGA_WHEEL:
        return Y(s->i_omega + s->sc->driveline.wheel_link[i]);
    case TVSIM__CH_FX:
        return EV_AT(fx, i);
    case TVSIM__CH_FY:
        return EV_AT(fy, i);
    case TVSIM__CH_FZ:
        return EV_AT(fz, i);
    case TVSIM__CH_KAPPA:
        return EV_AT(kappa, i);
    case TVSIM__CH_ALPHA:
        return EV_AT(alpha, i);
    case TVSIM__CH_LINK_OMEGA:
        return Y(s->i_omega + i);
    case TVSIM__CH_ELEMENT: /* after the stuck elements' torques are put in */
        return EV_AT(element_torque, i);
    case TVSIM__CH_POWER_DRIVE:
        return EV(p_work);
    case TVSIM__CH_POWER_LOSS:
        return EV(p_dissipated);
    case TVSIM__CH_ENERGY:
        return Y(s->i_work);
    case TVSIM__CH_DISSIPATED:
        return Y(s->i_work + 1);
    case TVSIM__CH_MOTOR_LOSS:
        return EV(p_motor_loss);
    case TVSIM__CH_MESH_LOSS:
        return EV(p_mesh_loss);
    case TVSIM__CH_P_ROLLING:
        return EV(p_rolling);
    case TVSIM__CH_P_AERO:
        return EV(p_aero);
    case TVSIM__CH_P_CORNERING:
        return EV(p_cornering);
    case TVSIM__CH_P_TIRE_LONG:
        return EV(p_tire_long);
    case TVSIM__CH_BATTERY_POWER:
        return EV(p_battery);
    case TVSIM__CH_BATTERY_ENERGY:
        return Y(s->i_work + 2);
    case TVSIM__CH_MZ_DEMAND:
        return EV(yaw_moment_demand);
    default:
        return INT_MIN;
    }
#undef EV
#undef EV_AT
#undef Y
}

/* Split the channels into copies and computed ones (tvsim_session.out_copies). */
static int plan_channels(tvsim_session *s)
{
    size_t n = (size_t)s->n_channels;
    s->out_copies = malloc(sizeof *s->out_copies * n);
    s->out_computed = malloc(sizeof *s->out_computed * n);
    if (!s->out_copies || !s->out_computed) return TVSIM_ENOMEM;
    s->n_out_copies = s->n_out_computed = 0;
    for (int c = 0; c < s->n_channels; c++) {
        int where = copy_source(s, &s->channels[c]);
        if (where == INT_MIN) {
            s->out_computed[s->n_out_computed++] = c;
        } else {
            s->out_copies[s->n_out_copies][0] = c;
            s->out_copies[s->n_out_copies++][1] = where;
        }
    }
    return TVSIM_OK;
}

int tvsim__outputs_setup(tvsim_session *s)
{
    const tvsim__driveline_def *def = &s->sc->driveline;
    char name[64];
    /* Room for the most, then only what this driveline has (memory per session). */
    s->channels = malloc(sizeof *s->channels * TVSIM__MAX_CHANNELS);
    if (!s->channels) return TVSIM_ENOMEM;
    s->n_channels = 0;
    add_channel(s, "t", "s", TVSIM__CH_TIME, 0);
    if (s->sc->mode == TVSIM__MODE_VEHICLE) {
        static const struct {
            const char *n, *u;
            int src;
        } body[] = {{"x", "m", TVSIM__CH_X},
                    {"y", "m", TVSIM__CH_Y},
                    {"psi", "rad", TVSIM__CH_PSI},
                    {"vx", "m/s", TVSIM__CH_VX},
                    {"vy", "m/s", TVSIM__CH_VY},
                    {"yaw_rate", "rad/s", TVSIM__CH_YAW_RATE},
                    {"yaw_rate_ref", "rad/s", TVSIM__CH_YAW_RATE_REF},
                    {"beta", "rad", TVSIM__CH_BETA},
                    {"ax", "m/s^2", TVSIM__CH_AX},
                    {"ay", "m/s^2", TVSIM__CH_AY},
                    {"steer", "rad", TVSIM__CH_STEER}};
        for (size_t i = 0; i < sizeof body / sizeof body[0]; i++)
            add_channel(s, body[i].n, body[i].u, body[i].src, 0);
        if (s->sc->body == TVSIM__BODY_TWO_TRACK) {
            static const struct {
                const char *stem, *u;
                int src;
            } per_wheel[] = {{"omega", "rad/s", TVSIM__CH_OMEGA_WHEEL},
                             {"torque", "N*m", TVSIM__CH_TORQUE_WHEEL},
                             {"fx", "N", TVSIM__CH_FX},
                             {"fy", "N", TVSIM__CH_FY},
                             {"fz", "N", TVSIM__CH_FZ},
                             {"kappa", "1", TVSIM__CH_KAPPA},
                             {"alpha", "rad", TVSIM__CH_ALPHA}};
            for (size_t c = 0; c < sizeof per_wheel / sizeof per_wheel[0]; c++)
                for (int i = 0; i < 4; i++) {
                    snprintf(name, sizeof name, "%s_%s", per_wheel[c].stem, wheel_tag[i]);
                    add_channel(s, name, per_wheel[c].u, per_wheel[c].src, i);
                }
            if (s->sc->controller.mode != TVSIM__CTRL_OFF) {
                add_channel(s, "yaw_moment_demand", "N*m", TVSIM__CH_MZ_DEMAND, 0);
                add_channel(s, "tvd_saturated", "1", TVSIM__CH_SATURATED, 0);
            }
            add_channel(s, "split_front", "1", TVSIM__CH_SPLIT_FRONT, 0);
            add_channel(s, "split_rear", "1", TVSIM__CH_SPLIT_REAR, 0);
            add_channel(s, "yaw_moment", "N*m", TVSIM__CH_YAW_MOMENT, 0);
        }
    } else {
        add_channel(s, "omega_left", "rad/s", TVSIM__CH_OMEGA_WHEEL, 0);
        add_channel(s, "omega_right", "rad/s", TVSIM__CH_OMEGA_WHEEL, 1);
        add_channel(s, "torque_left", "N*m", TVSIM__CH_TORQUE_WHEEL, 0);
        add_channel(s, "torque_right", "N*m", TVSIM__CH_TORQUE_WHEEL, 1);
    }
    for (int e = 0; e < def->n_elements; e++) {
        if (def->elements[e].role == TVSIM__ROLE_LOAD) continue;
        element_channel_name(&def->elements[e], name, sizeof name);
        add_channel(s, name, "N*m", TVSIM__CH_ELEMENT, e);
        /* Slip dissipation of each clutch and brake, T * s >= 0 (physics.md §1). */
        if (def->elements[e].kind == TVSIM__ELEM_FRICTION) {
            char pname[64];
            snprintf(pname, sizeof pname, "power_%.50s", name);
            add_channel(s, pname, "W", TVSIM__CH_ELEMENT_POWER, e);
        }
    }
    add_channel(s, "power_drive", "W", TVSIM__CH_POWER_DRIVE, 0);
    add_channel(s, "power_loss", "W", TVSIM__CH_POWER_LOSS, 0);
    add_channel(s, "energy", "J", TVSIM__CH_ENERGY, 0);
    add_channel(s, "energy_dissipated", "J", TVSIM__CH_DISSIPATED, 0);
    if (s->sc->body == TVSIM__BODY_TWO_TRACK)
        add_channel(s, "power_mesh_loss", "W", TVSIM__CH_MESH_LOSS, 0);
    if (s->sc->mode == TVSIM__MODE_VEHICLE && s->sc->body == TVSIM__BODY_TWO_TRACK) {
        add_channel(s, "power_motor_loss", "W", TVSIM__CH_MOTOR_LOSS, 0);
        add_channel(s, "power_rolling", "W", TVSIM__CH_P_ROLLING, 0);
        add_channel(s, "power_aero", "W", TVSIM__CH_P_AERO, 0);
        add_channel(s, "power_cornering", "W", TVSIM__CH_P_CORNERING, 0);
        add_channel(s, "power_tire_slip", "W", TVSIM__CH_P_TIRE_LONG, 0);
        add_channel(s, "power_battery", "W", TVSIM__CH_BATTERY_POWER, 0);
        add_channel(s, "energy_battery", "J", TVSIM__CH_BATTERY_ENERGY, 0);
    }
    if (s->sc->mode == TVSIM__MODE_RIG || s->sc->body == TVSIM__BODY_TWO_TRACK)
        for (int i = 0; i < def->n_links; i++) {
            snprintf(name, sizeof name, "link.%s.omega", def->links[i].name);
            add_channel(s, name, "rad/s", TVSIM__CH_LINK_OMEGA, i);
        }
    /* Mesh multipliers: the torque (or, for rows in radii, the force) each
     * ideal mesh carries (physics.md §1: lambda = lstsq(A^T, J w' - tau)). */
    for (int r = 0; r < def->n_rows; r++) {
        snprintf(name, sizeof name, "mesh.%s", def->rows[r].name);
        add_channel(s, name, def->rows[r].force_row ? "N" : "N*m", TVSIM__CH_MESH, r);
    }
    tvsim__channel *fit = realloc(s->channels, sizeof *s->channels * (size_t)s->n_channels);
    if (fit) s->channels = fit;
    return plan_channels(s);
}

int tvsim__outputs_find(const tvsim_session *s, tvsim__out_kind kind, int index)
{
    int source = kind == TVSIM__OUT_ELEMENT_TORQUE  ? TVSIM__CH_ELEMENT
                 : kind == TVSIM__OUT_ELEMENT_POWER ? TVSIM__CH_ELEMENT_POWER
                                                    : TVSIM__CH_LINK_OMEGA;
    for (int c = 0; c < s->n_channels; c++)
        if (s->channels[c].source == source && s->channels[c].index == index) return c;
    return -1;
}

/* Every channel's value at (t, y) from the right-hand side's quantities ev,
 * the stuck elements' torques tc and the rows' multipliers lambda. */
void tvsim__outputs_eval(const tvsim_session *s, double t, const double *y, tvsim__eval *ev,
                         const double *tc, const double *lambda, double *out)
{
    const tvsim__driveline_def *def = &s->sc->driveline;
    /* Stuck friction elements carry -lambda (§1). */
    for (int k = 0; k < s->dl.n_friction; k++)
        if (s->dl.state[k] == TVSIM__FRICTION_STICK)
            ev->element_torque[s->dl.friction_element[k]] = tc[k];
    /* Half-shaft torque T_hs = J w' - (torques from the road side) (§1b): the
     * road side is tyre + rolling resistance, rig loads and service brakes. */
    double road[4] = {0};
    int n_wheels = s->sc->mode == TVSIM__MODE_RIG         ? 2
                   : s->sc->body == TVSIM__BODY_TWO_TRACK ? 4
                                                          : 0;
    for (int i = 0; i < n_wheels; i++)
        road[i] = s->sc->mode == TVSIM__MODE_VEHICLE ? ev->tau_road[i] : 0.0;
    for (int e = 0; e < def->n_elements; e++) {
        const tvsim__element_def *el = &def->elements[e];
        if (el->role != TVSIM__ROLE_LOAD && el->role != TVSIM__ROLE_SERVICE_BRAKE) continue;
        for (int i = 0; i < n_wheels; i++)
            if (def->wheel_link[i] == el->link_a)
                road[i] += el->kind == TVSIM__ELEM_FRICTION ? -el->c_a * ev->element_torque[e]
                                                            : ev->element_torque[e];
    }
    double ths[4] = {0};
    for (int i = 0; i < n_wheels; i++) {
        int w = def->wheel_link[i];
        ths[i] = s->dl.inertia[w] * ev->omega_dot[w] - road[i];
    }
    const double *b = &y[s->i_body];
    int two_track = s->sc->mode == TVSIM__MODE_VEHICLE && s->sc->body == TVSIM__BODY_TWO_TRACK;
    int single = s->sc->body == TVSIM__BODY_SINGLE_TRACK;
    double vx = 0, vy = 0, r = 0;
    if (two_track) {
        vx = b[3];
        vy = b[4];
        r = b[5];
    } else if (single) {
        double cb, sb;
        tvsim__sincos(b[3], &sb, &cb);
        vx = s->sc->initial_speed * cb;
        vy = s->sc->initial_speed * sb;
        r = b[4];
    }
    /* Most channels are a value already at hand: copied without a switch. */
    const char *ev_bytes = (const char *)ev;
    for (int k = 0; k < s->n_out_copies; k++) {
        int where = s->out_copies[k][1];
        out[s->out_copies[k][0]] = where < 0 ? y[-1 - where] : *(const double *)(ev_bytes + where);
    }
    for (int k = 0; k < s->n_out_computed; k++) {
        const int c = s->out_computed[k];
        const tvsim__channel *ch = &s->channels[c];
        int i = ch->index;
        double val = 0.0;
        switch (ch->source) {
        case TVSIM__CH_TIME:
            val = t;
            break;
        case TVSIM__CH_VX:
            val = vx;
            break;
        case TVSIM__CH_VY:
            val = vy;
            break;
        case TVSIM__CH_YAW_RATE:
            val = r;
            break;
        case TVSIM__CH_BETA:
            /* atan2(v_y, x) = atan(v_y / x) for x > 0 (docs/tyres.md, fast functions) */
            val = single ? b[3] : tvsim__atan(vy / fmax(fabs(vx), 1e-9));
            break;
        case TVSIM__CH_STEER:
            val = 0.5 * (ev->steer[0] + ev->steer[1]);
            break;
        case TVSIM__CH_TORQUE_WHEEL:
            val = ths[i];
            break;
        case TVSIM__CH_SPLIT_FRONT:
        case TVSIM__CH_SPLIT_REAR: {
            /* Right wheel's share of the axle's drive torque, 0..1 (0.5 at zero). */
            int l = ch->source == TVSIM__CH_SPLIT_FRONT ? 0 : 2;
            double sum_abs = fabs(ths[l]) + fabs(ths[l + 1]);
            val = sum_abs > 1e-9 ? 0.5 + 0.5 * (ths[l + 1] - ths[l]) / sum_abs : 0.5;
            break;
        }
        case TVSIM__CH_YAW_MOMENT: {
            /* From the drive-torque difference (§5): (w/2 r)(dT_F cos d + dT_R), left +. */
            const tvsim__vehicle_def *v = &s->sc->vehicle;
            double d = 0.5 * (ev->steer[0] + ev->steer[1]);
            val = v->track_front / (2 * v->tire_front.radius) * (ths[1] - ths[0]) * tvsim__cos(d) +
                  v->track_rear / (2 * v->tire_rear.radius) * (ths[3] - ths[2]);
            break;
        }
        case TVSIM__CH_ELEMENT_POWER: {
            const tvsim__element_def *el = &def->elements[i];
            double slip =
                el->c_a * y[s->i_omega + el->link_a] -
                (el->link_b != TVSIM__GROUND ? el->c_b * y[s->i_omega + el->link_b] : 0.0);
            val = ev->element_torque[i] * slip;
            break;
        }
        case TVSIM__CH_MESH:
            val = lambda[i];
            break;
        case TVSIM__CH_SATURATED:
            val = ev->saturated;
            break;
        default:
            val = 0.0;
        }
        out[c] = val;
    }
}
