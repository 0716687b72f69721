/* Driveline mechanisms on the rig (physics.md §1, §3): the open differential
 * against its closed form, the NTU TVD (Chen et al. Table 2) with both brake
 * models, quasi-static torque splits from the network itself, and the spool. */
#include "driveline.h"
#include "testutil.h"

/* [C] Table 2 and the §3.3 reduction. */
static const double I_case = 2.0, I_wheel = 0.1, I3 = 0.01, I4 = 0.01;
static const double r = 0.032, r3 = 0.025, R3 = 0.05, R4 = 0.041;

static void open_differential(void)
{
    /* Equal loads: identical wheel speeds; closed form of §3.6 with the ramp. */
    tu_run eq = tu_run_file("scenarios/chen_conventional_equal.json");
    int same = 1;
    for (size_t i = 0; i < eq.n; i++)
        if (fabs(eq.data[i * eq.width + 1] - eq.data[i * eq.width + 2]) > 1e-9) same = 0;
    CHECK(same, "equal loads give equal wheel speeds at every sample");
    for (double t = 0.1; t <= 0.31; t += 0.1) {
        /* I_c a_c + 2 I_w a_c = tau_c - T_L - T_R, tau_c = 1000 t (ramp to 300 N*m in 0.3 s) */
        double w = (500.0 * t * t - 20.0 * t) / (I_case + 2 * I_wheel);
        CHECK_REL(tu_at(&eq, "omega_left", t), w, 1e-6, "open diff wheel speed closed form");
    }
    double w03 = (500.0 * 0.09 - 6.0) / 2.2, w05 = w03 + 0.2 * (300.0 - 20.0) / 2.2;
    CHECK_REL(tu_last(&eq, "omega_left"), w05, 1e-6, "open diff after the ramp");
    CHECK_REL(tu_last(&eq, "torque_left"), I_wheel * 280.0 / 2.2 + 10.0, 1e-6, "half-shaft torque");
    /* The bevel row's multiplier is the torque each side gear receives (§3.6 Q). */
    CHECK_REL(tu_last(&eq, "mesh.bevel"), tu_last(&eq, "torque_left"), 1e-9, "mesh torque = Q");
    tu_free(&eq);

    /* Unequal loads: equal half-shaft torques, w_L - w_R = (T_R - T_L) t / I_w. */
    tu_run un = tu_run_file("scenarios/chen_conventional_unequal.json");
    int equal_torque = 1;
    for (size_t i = 0; i < un.n; i++) {
        double tl = un.data[i * un.width + 3], tr = un.data[i * un.width + 4];
        if (fabs(tl - tr) > 1e-9 * (1 + fabs(tl))) equal_torque = 0;
    }
    CHECK(equal_torque, "unequal loads: both half-shafts carry the same torque");
    for (double t = 0.1; t <= 0.51; t += 0.2)
        CHECK_REL(tu_at(&un, "omega_left", t) - tu_at(&un, "omega_right", t),
                  (20.0 - 10.0) * t / I_wheel, 1e-6, "speed difference closed form");
    tu_free(&un);
}

static void ntu_prescribed(void)
{
    double a = r3 / r, b = R3 / R4;
    double m22 = a * a * 2 * I_wheel + I3 + 2 * b * b * I4;
    tu_run tb0 = tu_run_file("scenarios/chen_ntu_tb0.json");
    tu_run tb20 = tu_run_file("scenarios/chen_ntu_tb20.json");
    tu_run tb40 = tu_run_file("scenarios/chen_ntu_tb40.json");
    double worst = 0;
    for (size_t i = 0; i < tb0.n; i++)
        worst = fmax(worst, fabs(tb0.data[i * tb0.width + 1] - tb0.data[i * tb0.width + 2]));
    CHECK(worst < 1e-9, "Tb = 0 gives no speed difference (max %g rad/s)", worst);
    /* Initial slope of the speed difference: 2ab Tb / M22 (§3.3). */
    double d0 = tu_at(&tb20, "omega_right", 0.1) - tu_at(&tb20, "omega_left", 0.1);
    double d1 = tu_at(&tb20, "omega_right", 0.101) - tu_at(&tb20, "omega_left", 0.101);
    CHECK_REL((d1 - d0) / 0.001, 2 * a * b * 20.0 / m22, 1e-5, "initial slope 2ab Tb / M22");
    CHECK_NEAR(2 * a * b / m22, 11.776, 1e-3, "physics.md §3.3 figure 11.776 per N*m");
    /* Fig. 11: the braked (left) wheel drops, more for a larger Tb. */
    double l0 = tu_last(&tb0, "omega_left"), l20 = tu_last(&tb20, "omega_left"),
           l40 = tu_last(&tb40, "omega_left");
    CHECK(l0 > l20 && l20 > l40, "larger Tb, larger drop of the left wheel (%g > %g > %g)", l0, l20,
          l40);
    double s20 = tu_last(&tb20, "omega_right") - l20, s40 = tu_last(&tb40, "omega_right") - l40;
    CHECK(s40 > s20 && s20 > 0, "speed difference grows with Tb (%g, %g)", s20, s40);
    /* Fig. 12: R3 0.03 .. 0.05 has a small effect next to Tb. */
    tu_run r003 = tu_run_file("scenarios/chen_ntu_r3_003.json");
    tu_run r005 = tu_run_file("scenarios/chen_ntu_r3_005.json");
    double spread_r3 = fabs((tu_last(&r005, "omega_right") - tu_last(&r005, "omega_left")) -
                            (tu_last(&r003, "omega_right") - tu_last(&r003, "omega_left")));
    CHECK(spread_r3 < s40 - s20, "R3 effect (%g) smaller than the Tb 20 -> 40 effect (%g)",
          spread_r3, s40 - s20);
    tu_free(&tb0);
    tu_free(&tb20);
    tu_free(&tb40);
    tu_free(&r003);
    tu_free(&r005);
}

static void ntu_friction_brake(void)
{
    /* A real friction brake locks the TV gear, then Tb 20 and 40 give the same
     * speeds, at the locked ratio (1 - a/b) / (1 + a/b) (§3.3, §3.5). */
    double a = r3 / r, b = R3 / R4;
    tu_run f20 = tu_run_file("scenarios/chen_ntu_friction_tb20.json");
    tu_run f40 = tu_run_file("scenarios/chen_ntu_friction_tb40.json");
    CHECK_NEAR(tu_last(&f20, "link.tv_gear_left.omega"), 0.0, 1e-9, "the braked TV gear is locked");
    for (double t = 0.2; t <= 0.51; t += 0.1) {
        CHECK_REL(tu_at(&f20, "omega_left", t), tu_at(&f40, "omega_left", t), 1e-6,
                  "Tb 20 = Tb 40 (left)");
        CHECK_REL(tu_at(&f20, "omega_right", t), tu_at(&f40, "omega_right", t), 1e-6,
                  "Tb 20 = Tb 40 (right)");
    }
    CHECK_REL(tu_last(&f20, "omega_left") / tu_last(&f20, "omega_right"), (1 - a / b) / (1 + a / b),
              1e-6, "locked ratio 0.219");
    CHECK(fabs(tu_last(&f20, "brake_tv")) <= 20.0 + 1e-9,
          "a stuck brake carries at most its capacity");
    /* Before Tb the gear turns with the case: the brake really slipped first. */
    CHECK(tu_at(&f20, "link.tv_gear_left.omega", 0.1) > 0.1, "the TV gear turned before the brake");
    tu_free(&f20);
    tu_free(&f40);
}

/* Quasi-static split: hold both wheels (stuck rows), so every acceleration is
 * zero and the network's own multipliers give the half-shaft torques (§1).
 * command[k] is the k-th mechanism element's torque or capacity; friction
 * elements slip forwards (s > 0), as they do with both wheels at one speed. */
static void quasi_static_p(tvsim__mechanism mech, const tvsim__mechanism_params *p, double t_in,
                           const double *command, double *tl, double *tr)
{
    tvsim__driveline_def def;
    memset(&def, 0, sizeof def);
    int left = tvsim__dl_add_link(&def, "wheel_left", I_wheel);
    int right = tvsim__dl_add_link(&def, "wheel_right", I_wheel);
    int hc;
    tvsim_error err = {0};
    static const int no_signals[4] = {-1, -1, -1, -1};
    if (tvsim__build_axle(&def, mech, p, left, right, no_signals, "", &hc, &err) != TVSIM_OK) {
        fprintf(stderr, "%s\n", err.message);
        exit(2);
    }
    int n_mech = def.n_elements;
    tvsim__element_def *e = tvsim__dl_add_element(&def, "input", TVSIM__ELEM_TORQUE);
    e->link_a = hc;
    e->gain = t_in;
    for (int w = 0; w < 2; w++) {
        e = tvsim__dl_add_element(&def, w ? "hold_right" : "hold_left", TVSIM__ELEM_FRICTION);
        e->link_a = w ? right : left;
    }
    tvsim__driveline dl;
    CHECK(tvsim__driveline_init(&dl, &def, &err) == TVSIM_OK, "driveline init: %s", err.message);
    double tau[TVSIM__MAX_LINKS] = {0}, wdot[TVSIM__MAX_LINKS], lambda[TVSIM__MAX_ACTIVE_ROWS];
    int fk = 0;
    for (int k = 0; k < def.n_elements; k++) {
        const tvsim__element_def *el = &def.elements[k];
        double c = k < n_mech ? command[k] : el->gain;
        if (el->kind == TVSIM__ELEM_FRICTION) {
            if (k < n_mech) { /* slipping forwards: T = +capacity (§1) */
                tau[el->link_a] -= el->c_a * c;
                if (el->link_b != TVSIM__GROUND) tau[el->link_b] += el->c_b * c;
                dl.state[fk] = TVSIM__FRICTION_SLIP_POS;
            } else {
                dl.state[fk] = TVSIM__FRICTION_STICK;
            }
            fk++;
        } else if (el->kind == TVSIM__ELEM_TORQUE) {
            tau[el->link_a] += k < n_mech ? -c : c; /* a mechanism's torque element brakes */
        } else {
            tau[el->link_a] += el->ratio * c;
        }
    }
    tvsim__dl_mode *mode = tvsim__driveline_mode(&dl, &err);
    CHECK(mode && mode->dof == 0, "%s: wheels held leave no free coordinate",
          tvsim__mechanism_name(mech));
    if (!mode) exit(2);
    tvsim__driveline_accel(mode, dl.n, tau, wdot);
    tvsim__driveline_multipliers(&dl, mode, wdot, tau, lambda);
    /* The holding rows are last; the driveline delivers minus their torque. */
    *tl = -lambda[mode->n_active - 2];
    *tr = -lambda[mode->n_active - 1];
    tvsim__driveline_release(&dl);
}

static void quasi_static(tvsim__mechanism mech, double t_in, double tb, double *tl, double *tr)
{
    tvsim__mechanism_params p;
    tvsim__mechanism_defaults(mech, &p);
    double cmd[4] = {tb, tb, tb, tb};
    quasi_static_p(mech, &p, t_in, cmd, tl, tr);
}

static void quasi_static_splits(void)
{
    double tl, tr, a = r3 / r, b = R3 / R4;
    quasi_static(TVSIM__MECH_OPEN, 300.0, 0.0, &tl, &tr);
    CHECK_NEAR(tl, 150.0, 1e-9, "open: T_L = T_H / 2");
    CHECK_NEAR(tr, 150.0, 1e-9, "open: T_R = T_H / 2");
    for (double tb = 0.0; tb <= 40.0; tb += 20.0) {
        quasi_static(TVSIM__MECH_NTU, 300.0, tb, &tl, &tr);
        CHECK_NEAR(tr - tl, (b / a) * tb, 1e-9, "NTU: T_R - T_L = (b/a) Tb");
        CHECK_NEAR(tr + tl, 300.0 - tb, 1e-9, "NTU: T_R + T_L = T - Tb");
    }
    CHECK_NEAR(b / a, 1.561, 1e-3, "physics.md §3.3 ratio 1.561");

    tvsim__mechanism_params p;
    /* AYC (§2.1): CL1 gives +Tc to the right, sum T_H - (u1 - 1) Tc; CL2 gives -Tc. */
    tvsim__mechanism_defaults(TVSIM__MECH_AYC, &p);
    double cl1[2] = {100.0, 0.0}, cl2[2] = {0.0, 100.0};
    quasi_static_p(TVSIM__MECH_AYC, &p, 1000.0, cl1, &tl, &tr);
    CHECK_NEAR(tr - tl, 100.0, 1e-9, "AYC CL1: T_R - T_L = +Tc");
    CHECK_NEAR(tr + tl, 1000.0 - (p.u1 - 1.0) * 100.0, 1e-9, "AYC CL1: sum T_H - (u1-1) Tc");
    /* CL2 slips backwards at equal wheel speeds (w2 = wH/u2 < wR): T = -Tc. */
    cl2[1] = -100.0;
    quasi_static_p(TVSIM__MECH_AYC, &p, 1000.0, cl2, &tl, &tr);
    CHECK_NEAR(tr - tl, -100.0, 1e-9, "AYC CL2: T_R - T_L = -Tc");
    CHECK_NEAR(tr + tl, 1000.0 - (1.0 - 1.0 / p.u2) * 100.0, 1e-9,
               "AYC CL2: sum T_H - (1-1/u2) Tc");
    /* Magna (§2.2): the engaged side gets rho_B Tc more; sum T_H - (rho_A - rho_B) Tc. */
    tvsim__mechanism_defaults(TVSIM__MECH_MAGNA, &p);
    double mg[2] = {0.0, 100.0}, rho_a = 1.0 / p.u_diff, rho_b = 1.0 / p.u_clutch;
    quasi_static_p(TVSIM__MECH_MAGNA, &p, 1000.0, mg, &tl, &tr);
    CHECK_NEAR(tr - tl, rho_b * 100.0, 1e-9, "Magna right clutch: T_R - T_L = rho_B Tc");
    CHECK_NEAR(tr + tl, 1000.0 - (rho_a - rho_b) * 100.0, 1e-9,
               "Magna: sum T_H - (rho_A - rho_B) Tc");
    /* ZF (§2.3): braking the right member gives T_R - T_L = T_B / k, sum T_H - T_B. */
    tvsim__mechanism_defaults(TVSIM__MECH_ZF, &p);
    double zf[2] = {0.0, 20.0};
    quasi_static_p(TVSIM__MECH_ZF, &p, 1000.0, zf, &tl, &tr);
    CHECK_NEAR(tr - tl, 20.0 / p.k, 1e-9, "ZF: T_R - T_L = T_B / k");
    CHECK_NEAR(tr + tl, 1000.0 - 20.0, 1e-9, "ZF: sum T_H - T_B");
    /* Superposition (§4.2): T_L - T_R = G T_cm, the sum is the input. */
    tvsim__mechanism_defaults(TVSIM__MECH_SUPERPOSITION, &p);
    double cm[1] = {30.0};
    quasi_static_p(TVSIM__MECH_SUPERPOSITION, &p, 1000.0, cm, &tl, &tr);
    CHECK_NEAR(tl - tr, p.superposition_ratio * 30.0, 1e-9, "superposition: T_L - T_R = G T_cm");
    CHECK_NEAR(tl + tr, 1000.0, 1e-9, "superposition: sum = T_H");
    /* With 97 % meshes the control motor's power reaches the wheels with eta:
     * T_L - T_R = eta G T_cm while it drives (physics.md §4.3). */
    tvsim__mechanism_defaults(TVSIM__MECH_SUPERPOSITION, &p);
    p.mesh_efficiency = 0.97;
    quasi_static_p(TVSIM__MECH_SUPERPOSITION, &p, 1000.0, cm, &tl, &tr);
    CHECK_NEAR(tl - tr, 0.97 * p.superposition_ratio * 30.0, 1e-9,
               "lossy superposition: eta G T_cm");
    /* eLSD: a clutch between the side gears, slipping left-faster, moves 2 Tc right. */
    tvsim__mechanism_defaults(TVSIM__MECH_ELSD, &p);
    double lsd[1] = {50.0};
    quasi_static_p(TVSIM__MECH_ELSD, &p, 1000.0, lsd, &tl, &tr);
    CHECK_NEAR(tr - tl, 100.0, 1e-9, "eLSD: T_R - T_L = 2 Tc");
    CHECK_NEAR(tr + tl, 1000.0, 1e-9, "eLSD: the sum is the input");
}

static void spool(void)
{
    tu_run lk =
        tu_run_json("{\"mode\":\"rig\",\"duration\":0.5,\"output\":{\"rate\":100},"
                    "\"driveline\":{\"mechanism\":\"locked\",\"params\":{\"case_inertia\":2}},"
                    "\"rig\":{\"input_torque\":100,\"load_left\":10,\"load_right\":30}}");
    CHECK_NEAR(tu_last(&lk, "omega_left"), tu_last(&lk, "omega_right"), 1e-9,
               "spool: equal speeds");
    CHECK_REL(tu_last(&lk, "omega_left"), 0.5 * (100.0 - 40.0) / 2.2, 1e-6, "spool: closed form");
    CHECK_NEAR(tu_last(&lk, "torque_right") - tu_last(&lk, "torque_left"), 20.0, 1e-6,
               "spool: the torque follows the load");
    tu_free(&lk);
}

int main(void)
{
    open_differential();
    ntu_prescribed();
    ntu_friction_brake();
    quasi_static_splits();
    spool();
    return tu_finish();
}
