/* Building driveline networks from links, rows and elements, and the built-in
 * axle mechanisms made of them (physics.md §1, §3, §3.6, §5). */
#include <stdio.h>
#include <string.h>

#include "internal.h"

int tvsim__dl_add_link(tvsim__driveline_def *dl, const char *name, double inertia)
{
    if (dl->n_links >= TVSIM__MAX_LINKS) return -1;
    tvsim__link_def *l = &dl->links[dl->n_links];
    snprintf(l->name, sizeof l->name, "%s", name);
    l->inertia = inertia;
    return dl->n_links++;
}

int tvsim__dl_find_link(const tvsim__driveline_def *dl, const char *name)
{
    for (int i = 0; i < dl->n_links; i++)
        if (strcmp(dl->links[i].name, name) == 0) return i;
    return -1;
}

int tvsim__dl_add_row(tvsim__driveline_def *dl, const char *name, int n, const int *links,
                      const double *coefs)
{
    if (dl->n_rows >= TVSIM__MAX_ROWS || n < 1 || n > TVSIM__ROW_TERMS) return -1;
    tvsim__row_def *r = &dl->rows[dl->n_rows];
    snprintf(r->name, sizeof r->name, "%s", name);
    r->n_terms = n;
    for (int k = 0; k < n; k++) {
        r->link[k] = links[k];
        r->coef[k] = coefs[k];
    }
    r->efficiency = 1.0;
    r->input_term = 0;
    r->ref_term = -1;
    r->sum_term = -1;
    r->scale_mask = 0;
    return dl->n_rows++;
}

void tvsim__dl_row_losses(tvsim__driveline_def *dl, int row, double efficiency, int input_term,
                          int ref_term, unsigned scale_mask, int sum_term)
{
    tvsim__row_def *r = &dl->rows[row];
    r->efficiency = efficiency;
    r->input_term = input_term;
    r->ref_term = ref_term;
    r->scale_mask = scale_mask;
    r->sum_term = sum_term;
}

tvsim__element_def *tvsim__dl_add_element(tvsim__driveline_def *dl, const char *name,
                                          tvsim__element_kind kind)
{
    if (dl->n_elements >= TVSIM__MAX_ELEMENTS) return NULL;
    tvsim__element_def *e = &dl->elements[dl->n_elements++];
    memset(e, 0, sizeof *e);
    snprintf(e->name, sizeof e->name, "%s", name);
    e->kind = kind;
    e->link_b = TVSIM__GROUND;
    e->c_a = e->c_b = 1.0;
    e->signal = -1;
    e->gain = 1.0;
    e->ratio = 1.0;
    e->wheel = -1;
    return e;
}

static int add_link_checked(tvsim__driveline_def *dl, const char *prefix, const char *name,
                            double inertia, tvsim_error *err)
{
    char full[TVSIM__NAME_MAX];
    snprintf(full, sizeof full, "%s%s", prefix, name);
    int id = tvsim__dl_add_link(dl, full, inertia);
    if (id < 0)
        tvsim__fail(err, TVSIM_ESCENARIO, "/driveline", "too many links (at most %d)",
                    TVSIM__MAX_LINKS);
    return id;
}

static int add_row_checked(tvsim__driveline_def *dl, const char *name, int n, const int *links,
                           const double *coefs, tvsim_error *err)
{
    if (tvsim__dl_add_row(dl, name, n, links, coefs) < 0)
        return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline", "too many constraints (at most %d)",
                           TVSIM__MAX_ROWS);
    return TVSIM_OK;
}

/* Channel "<kind>_<axle prefix><rest>": clutch_1, clutch_rear_1, brake_tv, motor_control. */
static void set_channel(tvsim__element_def *e, const char *kind, const char *prefix,
                        const char *what)
{
    size_t n = strlen(kind);
    const char *rest = strncmp(what, kind, n) == 0 && what[n] == '_' ? what + n + 1 : what;
    char p[16];
    snprintf(p, sizeof p, "%s", prefix);
    if (!*rest && *p) p[strlen(p) - 1] = '\0'; /* "rear_" alone -> "rear" */
    snprintf(e->channel, sizeof e->channel, "%s_%s%s", kind, p, rest);
}

/* A clutch (b a link) or brake (b = ground) commanded by a capacity signal. */
static int add_friction(tvsim__driveline_def *dl, const char *prefix, const char *what, int a,
                        double c_a, int b, double c_b, int signal, tvsim_error *err)
{
    char name[TVSIM__NAME_MAX];
    snprintf(name, sizeof name, "%s%s", prefix, what);
    tvsim__element_def *e = tvsim__dl_add_element(dl, name, TVSIM__ELEM_FRICTION);
    if (!e)
        return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline", "too many elements (at most %d)",
                           TVSIM__MAX_ELEMENTS);
    set_channel(e, strncmp(what, "brake", 5) == 0 ? "brake" : "clutch", prefix, what);
    e->role = TVSIM__ROLE_ACTUATOR;
    e->link_a = a;
    e->c_a = c_a;
    e->link_b = b;
    e->c_b = c_b;
    e->signal = signal;
    return TVSIM_OK;
}

int tvsim__build_axle(tvsim__driveline_def *dl, tvsim__mechanism mech,
                      const tvsim__mechanism_params *p, int left, int right, const int *signals,
                      const char *prefix, int *case_link, tvsim_error *err)
{
    *case_link = -1;
    dl->links[left].inertia += p->side_gear_inertia;
    dl->links[right].inertia += p->side_gear_inertia;
    char name[TVSIM__NAME_MAX];
    if (mech == TVSIM__MECH_NONE || mech == TVSIM__MECH_IN_WHEEL) return TVSIM_OK;
    int hc = add_link_checked(dl, prefix, "case", p->case_inertia, err);
    if (hc < 0) return TVSIM_ESCENARIO;
    *case_link = hc;
    if (mech == TVSIM__MECH_OPEN) {
        /* Bevel differential with massless pinions: w_L + w_R - 2 w_H = 0 (§1, §3.6). */
        int l[3] = {left, right, hc};
        double c[3] = {1.0, 1.0, -2.0};
        snprintf(name, sizeof name, "%sbevel", prefix);
        return add_row_checked(dl, name, 3, l, c, err);
    }
    if (mech == TVSIM__MECH_LOCKED) {
        /* Spool: both wheels turn with the case. */
        int l1[2] = {left, hc}, l2[2] = {right, hc};
        double c[2] = {1.0, -1.0};
        snprintf(name, sizeof name, "%sspool_left", prefix);
        if (add_row_checked(dl, name, 2, l1, c, err)) return TVSIM_ESCENARIO;
        snprintf(name, sizeof name, "%sspool_right", prefix);
        return add_row_checked(dl, name, 2, l2, c, err);
    }
    if (mech == TVSIM__MECH_NTU) {
        /* NTU TVD [C]: compound pinion (spin relative to the case) meshing with the
         * side gears (r, r3) and the TV gears (R4, R3); eqs. (7)-(10), §3.2. */
        int pin = add_link_checked(dl, prefix, "pinion", p->pinion_inertia, err);
        int tvr = add_link_checked(dl, prefix, "tv_gear_right", p->tv_gear_inertia, err);
        int tvl = add_link_checked(dl, prefix, "tv_gear_left", p->tv_gear_inertia, err);
        if (pin < 0 || tvr < 0 || tvl < 0) return TVSIM_ESCENARIO;
        struct {
            const char *n;
            int a;
            double ra, rp;
        } rows[4] = {
            {"mesh_side_right", right, p->r, -p->r3},      /* r(w_R - w_c) - r3 w_p = 0 */
            {"mesh_side_left", left, p->r, +p->r3},        /* r(w_L - w_c) + r3 w_p = 0 */
            {"mesh_tv_right", tvr, p->big_r4, -p->big_r3}, /* R4(w_TR - w_c) - R3 w_p = 0 */
            {"mesh_tv_left", tvl, p->big_r4, +p->big_r3},  /* R4(w_TL - w_c) + R3 w_p = 0 */
        };
        for (int k = 0; k < 4; k++) {
            int l[3] = {rows[k].a, hc, pin};
            double c[3] = {rows[k].ra, -rows[k].ra, rows[k].rp};
            snprintf(name, sizeof name, "%s%s", prefix, rows[k].n);
            if (add_row_checked(dl, name, 3, l, c, err)) return TVSIM_ESCENARIO;
            dl->rows[dl->n_rows - 1].force_row = 1;
            /* The mesh slides between the gear (relative to the case) and the pinion. */
            tvsim__dl_row_losses(dl, dl->n_rows - 1, p->mesh_efficiency, 0, 1, 1u << 2, -1);
        }
        /* The brake on one TV gear: the paper's constant torque, or a real
         * friction brake against the casing (§3.5 caveat). */
        int braked = p->brake_side == 0 ? tvl : tvr;
        snprintf(name, sizeof name, "%stv", prefix);
        tvsim__element_def *e = tvsim__dl_add_element(
            dl, name,
            p->brake_model == TVSIM__BRAKE_PRESCRIBED ? TVSIM__ELEM_TORQUE : TVSIM__ELEM_FRICTION);
        if (!e) return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline", "too many elements");
        e->role = TVSIM__ROLE_ACTUATOR;
        set_channel(e, "brake", prefix, "tv");
        e->link_a = braked;
        e->link_b = TVSIM__GROUND;
        e->signal = signals[0];
        /* A prescribed brake torque acts backwards on the gear: -Tb ([C] eq. 6). */
        e->gain = p->brake_model == TVSIM__BRAKE_PRESCRIBED ? -1.0 : 1.0;
        return TVSIM_OK;
    }
    if (mech == TVSIM__MECH_ELSD) {
        /* Open differential plus a clutch pack between the side gears: it drives
         * the slower wheel and drags the faster one. */
        int l[3] = {left, right, hc};
        double c[3] = {1.0, 1.0, -2.0};
        snprintf(name, sizeof name, "%sbevel", prefix);
        if (add_row_checked(dl, name, 3, l, c, err)) return TVSIM_ESCENARIO;
        return add_friction(dl, prefix, "clutch_lsd", left, 1.0, right, 1.0, signals[0], err);
    }
    if (mech == TVSIM__MECH_AYC || mech == TVSIM__MECH_MAGNA || mech == TVSIM__MECH_ZF ||
        mech == TVSIM__MECH_SUPERPOSITION) {
        /* All four keep a bevel differential between the wheels and the case. */
        int l[3] = {left, right, hc};
        double c[3] = {1.0, 1.0, -2.0};
        snprintf(name, sizeof name, "%sbevel", prefix);
        if (add_row_checked(dl, name, 3, l, c, err)) return TVSIM_ESCENARIO;
    }
    if (mech == TVSIM__MECH_AYC) {
        /* [A] §2.1: aux 1 overdriven (w1 = u1 wH), aux 2 underdriven (w2 = wH/u2),
         * both clutched to the right half-axle. CL1 sends torque right, CL2 left. */
        int a1 = add_link_checked(dl, prefix, "aux_1", p->aux_inertia, err);
        int a2 = add_link_checked(dl, prefix, "aux_2", p->aux_inertia, err);
        if (a1 < 0 || a2 < 0) return TVSIM_ESCENARIO;
        int l1[2] = {a1, hc}, l2[2] = {a2, hc};
        double c1[2] = {1.0, -p->u1}, c2[2] = {1.0, -1.0 / p->u2};
        snprintf(name, sizeof name, "%sstep_up", prefix);
        if (add_row_checked(dl, name, 2, l1, c1, err)) return TVSIM_ESCENARIO;
        tvsim__dl_row_losses(dl, dl->n_rows - 1, p->mesh_efficiency, 1, -1, 1u << 0, -1);
        snprintf(name, sizeof name, "%sstep_down", prefix);
        if (add_row_checked(dl, name, 2, l2, c2, err)) return TVSIM_ESCENARIO;
        tvsim__dl_row_losses(dl, dl->n_rows - 1, p->mesh_efficiency, 1, -1, 1u << 0, -1);
        if (add_friction(dl, prefix, "clutch_1", a1, 1.0, right, 1.0, signals[0], err) ||
            add_friction(dl, prefix, "clutch_2", a2, 1.0, right, 1.0, signals[1], err))
            return TVSIM_ESCENARIO;
        return TVSIM_OK;
    }
    if (mech == TVSIM__MECH_MAGNA) {
        /* [A] §2.2: per side an aux link at rho_A wH, clutched to that half-axle's
         * plate at rho_B w_k; slip rho_A wH - rho_B w_k > 0 sends torque to side k. */
        double rho_a = 1.0 / p->u_diff, rho_b = 1.0 / p->u_clutch;
        int wheel[2] = {left, right};
        static const char *const aux[2] = {"aux_left", "aux_right"};
        static const char *const cl[2] = {"clutch_left", "clutch_right"};
        for (int k = 0; k < 2; k++) {
            int a = add_link_checked(dl, prefix, aux[k], p->aux_inertia, err);
            if (a < 0) return TVSIM_ESCENARIO;
            int l[2] = {a, hc};
            double c[2] = {1.0, -rho_a};
            snprintf(name, sizeof name, "%s%s_stage", prefix, aux[k]);
            if (add_row_checked(dl, name, 2, l, c, err)) return TVSIM_ESCENARIO;
            tvsim__dl_row_losses(dl, dl->n_rows - 1, p->mesh_efficiency, 1, -1, 1u << 0, -1);
            if (add_friction(dl, prefix, cl[k], a, 1.0, wheel[k], rho_b, signals[k], err))
                return TVSIM_ESCENARIO;
        }
        return TVSIM_OK;
    }
    if (mech == TVSIM__MECH_ZF) {
        /* [A] §2.3: per side a Willis row (1+k) wH = w_axle + k w_c (case as the
         * carrier); a brake holds c against the casing. Braking the right member
         * (for w_c > 0) sends torque right: T_R - T_L = T_B / k. */
        int wheel[2] = {left, right};
        static const char *const member[2] = {"brake_member_left", "brake_member_right"};
        static const char *const br[2] = {"brake_left", "brake_right"};
        for (int k = 0; k < 2; k++) {
            int m = add_link_checked(dl, prefix, member[k], p->aux_inertia, err);
            if (m < 0) return TVSIM_ESCENARIO;
            int l[3] = {wheel[k], m, hc};
            double c[3] = {1.0, p->k, -(1.0 + p->k)};
            snprintf(name, sizeof name, "%swillis_%s", prefix, k ? "right" : "left");
            if (add_row_checked(dl, name, 3, l, c, err)) return TVSIM_ESCENARIO;
            /* Willis (§1 lossy planetary): the coefficient-1 term (the axle) is the
             * input relative to the case, the k term carries eta, the case sums. */
            tvsim__dl_row_losses(dl, dl->n_rows - 1, p->mesh_efficiency, 0, 2, 1u << 1, 2);
            if (add_friction(dl, prefix, br[k], m, 1.0, TVSIM__GROUND, 1.0, signals[k], err))
                return TVSIM_ESCENARIO;
        }
        return TVSIM_OK;
    }
    if (mech == TVSIM__MECH_SUPERPOSITION) {
        /* [H] §4.2 stand-in: w_M - (G/2)(w_L - w_R) = 0, so the control motor
         * stands still in straight driving and T_L - T_R = G T_cm. */
        int m = add_link_checked(dl, prefix, "control_motor", p->control_motor_inertia, err);
        if (m < 0) return TVSIM_ESCENARIO;
        int l[3] = {m, left, right};
        double g = p->superposition_ratio, c[3] = {1.0, -g / 2.0, g / 2.0};
        snprintf(name, sizeof name, "%ssuperposition", prefix);
        if (add_row_checked(dl, name, 3, l, c, err)) return TVSIM_ESCENARIO;
        /* The control motor's power passes the gears to the wheels with eta. */
        tvsim__dl_row_losses(dl, dl->n_rows - 1, p->mesh_efficiency, 0, -1, (1u << 1) | (1u << 2),
                             -1);
        snprintf(name, sizeof name, "%scontrol", prefix);
        tvsim__element_def *e = tvsim__dl_add_element(dl, name, TVSIM__ELEM_MOTOR);
        if (!e) return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline", "too many elements");
        e->role = TVSIM__ROLE_ACTUATOR;
        set_channel(e, "motor", prefix, "control");
        e->link_a = m;
        e->signal = signals[0];
        e->max_torque = p->control_max_torque;
        e->max_speed = p->control_max_speed;
        e->max_power = p->control_max_power;
        return TVSIM_OK;
    }
    return tvsim__fail(err, TVSIM_ESCENARIO, "/driveline/mechanism", "unknown mechanism");
}

const tvsim__actuator_def *tvsim__mechanism_actuators(tvsim__mechanism mech, int *count)
{
    static const tvsim__actuator_def ntu[] = {
        {"tv_brake", "N*m", 1e4, 0, "torque (or capacity) of the brake on the TV gear"}};
    static const tvsim__actuator_def ayc[] = {
        {"clutch_1", "N*m", 1e4, 0,
         "capacity of CL1 (overdriven aux 1 - right axle): torque to the right"},
        {"clutch_2", "N*m", 1e4, 0,
         "capacity of CL2 (underdriven aux 2 - right axle): torque to the left"}};
    static const tvsim__actuator_def magna[] = {
        {"clutch_left", "N*m", 1e4, 0, "capacity of the left clutch: torque to the left"},
        {"clutch_right", "N*m", 1e4, 0, "capacity of the right clutch: torque to the right"}};
    static const tvsim__actuator_def zf[] = {
        {"brake_left", "N*m", 1e4, 0, "capacity of brake B2 (left multiplier): torque to the left"},
        {"brake_right", "N*m", 1e4, 0,
         "capacity of brake B1 (right multiplier): torque to the right"}};
    static const tvsim__actuator_def sup[] = {
        {"control_motor", "N*m", 1e4, 1, "control motor torque command (+ sends torque left)"}};
    static const tvsim__actuator_def elsd[] = {
        {"lsd_clutch", "N*m", 1e4, 0, "capacity of the limited-slip clutch pack"}};
    switch (mech) {
    case TVSIM__MECH_NTU:
        *count = 1;
        return ntu;
    case TVSIM__MECH_AYC:
        *count = 2;
        return ayc;
    case TVSIM__MECH_MAGNA:
        *count = 2;
        return magna;
    case TVSIM__MECH_ZF:
        *count = 2;
        return zf;
    case TVSIM__MECH_SUPERPOSITION:
        *count = 1;
        return sup;
    case TVSIM__MECH_ELSD:
        *count = 1;
        return elsd;
    default:
        *count = 0;
        return NULL;
    }
}
