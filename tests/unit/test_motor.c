/* Motor and inverter losses (physics.md §4.4, [H] eqs. 7-12), efficiency maps,
 * and the battery energy they add up to. */
#include "internal.h"
#include "testutil.h"

static void pmsm_closed_form(void)
{
    tvsim_pmsm m = {.pole_pairs = 4,
                    .flux = 0.08,
                    .resistance = 0.015,
                    .inductance_q = 2e-4,
                    .iron_resistance = 100,
                    .inverter_drop = 1.0};
    double torque = 30.0, speed = 314.159;
    tvsim_motor_losses l = tvsim_pmsm_losses(&m, torque, speed);
    /* By hand: i_oq = T/(p psi); v_od = -w_e L_q i_oq, v_oq = w_e psi (eq. 11);
     * i_d = v_od/R_c, i_q = i_oq + v_oq/R_c (eq. 9). */
    double we = 4 * speed, ioq = 30.0 / (4 * 0.08);
    double vod = -we * 2e-4 * ioq, voq = we * 0.08;
    double id = vod / 100, iq = ioq + voq / 100;
    CHECK_REL(l.copper, 0.015 * (id * id + iq * iq), 1e-12, "eq. 7 copper loss");
    CHECK_REL(l.iron, (vod * vod + voq * voq) / 100, 1e-12, "eq. 8 iron loss");
    CHECK_REL(l.inverter, 1.0 * sqrt(id * id + iq * iq), 1e-12, "eq. 12 inverter loss");
    double eff = torque * speed / (torque * speed + l.copper + l.iron + l.inverter);
    CHECK(eff > 0.9 && eff < 0.99, "a plausible part-load efficiency (%g)", eff);
    /* Iron loss grows with speed squared at zero torque; copper with torque squared. */
    tvsim_motor_losses a = tvsim_pmsm_losses(&m, 0.0, 100.0), b = tvsim_pmsm_losses(&m, 0.0, 200.0);
    CHECK_REL(b.iron, 4.0 * a.iron, 1e-12, "iron loss ~ speed^2");
    tvsim_motor_losses c = tvsim_pmsm_losses(&m, 20.0, 0.0), d = tvsim_pmsm_losses(&m, 40.0, 0.0);
    CHECK_REL(d.copper, 4.0 * c.copper, 1e-12, "copper loss ~ torque^2 at standstill");
}

static void efficiency_map(void)
{
    tvsim__efficiency_map map = {.n_speed = 2,
                                 .n_torque = 2,
                                 .speed = {0, 100},
                                 .torque = {0, 50},
                                 .efficiency = {0.8, 0.9, 0.85, 0.95}};
    CHECK_NEAR(tvsim__map_efficiency(&map, 0, 0), 0.8, 1e-12, "corner");
    CHECK_NEAR(tvsim__map_efficiency(&map, 100, 50), 0.95, 1e-12, "corner");
    CHECK_NEAR(tvsim__map_efficiency(&map, 50, 25), 0.875, 1e-12, "bilinear centre");
    CHECK_NEAR(tvsim__map_efficiency(&map, -50, -25), 0.875, 1e-12, "by magnitude");
    CHECK_NEAR(tvsim__map_efficiency(&map, 500, 25), 0.9, 1e-12, "clamped beyond the grid");
    tvsim__motor_def m = {.loss_model = TVSIM__LOSS_MAP, .map = map};
    /* Motoring draws P/eta, generating returns P*eta. */
    CHECK_NEAR(tvsim__motor_loss(&m, 50, 100), 50 * 100 * (1 / 0.95 - 1), 1e-9, "motoring loss");
    CHECK_NEAR(tvsim__motor_loss(&m, -50, 100), 50 * 100 * (1 - 0.95), 1e-9, "generating loss");
}

static double integral(const tu_run *r, const char *name)
{
    int c = tu_channel(r, name);
    double s = 0;
    for (size_t i = 1; i < r->n; i++)
        s += 0.5 * (r->data[i * r->width + c] + r->data[(i - 1) * r->width + c]) *
             (r->data[i * r->width] - r->data[(i - 1) * r->width]);
    return s;
}

static void battery_energy(void)
{
    /* Battery energy = motor work + motor losses, integrated alongside. */
    tu_run r = tu_run_json(
        "{\"vehicle\":\"toyota_new_ev\",\"duration\":6,\"output\":{\"rate\":1000},"
        "\"solver\":{\"rtol\":1e-8,\"atol\":1e-8},"
        "\"driveline\":{\"mechanism\":\"superposition\"},"
        "\"driver\":{\"initial_speed\":10,\"steer\":[[0,0],[1,0.05]],"
        "\"throttle\":[[0,0.5],[3,0.5],[3.1,0]],\"drive_torque\":[[0,0],[3,0],[3.1,-20]]},"
        "\"actuators\":{\"control_motor\":[[0,0],[2,0],[2.2,-20]]}}");
    double losses = integral(&r, "power_motor_loss");
    CHECK(losses > 100.0, "the motors lost energy (%g J)", losses);
    CHECK_REL(tu_last(&r, "energy_battery") - tu_last(&r, "energy"), losses, 2e-3,
              "battery - motor work = integral of the losses");
    CHECK(tu_at(&r, "power_battery", 4.0) < 0, "regeneration charges the battery");
    tu_free(&r);
    /* A map model (flat 90 %): battery = work / 0.9 while motoring. */
    tu_run m =
        tu_run_json("{\"vehicle\":{\"preset\":\"toyota_new_ev\",\"motor\":{\"loss_model\":\"map\","
                    "\"efficiency_map\":{\"speed\":[0,2000],\"torque\":[0,100],"
                    "\"efficiency\":[[0.9,0.9],[0.9,0.9]]}}},\"duration\":3,"
                    "\"solver\":{\"rtol\":1e-8,\"atol\":1e-8},"
                    "\"driver\":{\"initial_speed\":10,\"throttle\":0.5}}");
    CHECK_REL(tu_last(&m, "energy_battery"), tu_last(&m, "energy") / 0.9, 1e-6, "map: P / eta");
    tu_free(&m);
}

static void driving_resistance(void)
{
    /* §4.5: P_rr = mu_r M g V and P_ar = rho A C_d V^3 / 2 at steady speed on a
     * straight (the rolling term from the wheel loads, so the sum is M g). */
    tu_run r = tu_run_json(
        "{\"vehicle\":\"toyota_new_ev\",\"duration\":30,"
        "\"controller\":{\"speed\":{\"target\":20}},\"driver\":{\"initial_speed\":20}}");
    double v = tu_last(&r, "vx");
    CHECK_REL(tu_last(&r, "power_rolling"), 5.0e-3 * 750 * 9.80665 * v, 1e-3, "P_rr = mu_r M g V");
    CHECK_REL(tu_last(&r, "power_aero"), 0.5 * 1.2 * 0.392 * v * v * v, 1e-6,
              "P_ar = rho A Cd V^3 / 2");
    CHECK(fabs(tu_last(&r, "power_cornering")) < 1e-6, "no cornering drag on a straight");
    tu_free(&r);
}

static void hirano_losses(void)
{
    /* [H] §4.7: electrical loss rises steeply with a large DYC torque. At
     * R = 60 m, 40 km/h beta = 0 control saturates the 40 N*m control motor and
     * draws far more battery energy than yaw-rate control. */
    tu_run beta = tu_run_file("scenarios/hirano_r60_40kmh_beta0.json");
    tu_run yaw = tu_run_file("scenarios/hirano_r60_40kmh_yaw.json");
    CHECK_NEAR(fabs(tu_last(&beta, "motor_control")), 40.0, 1e-6, "beta = 0 saturates at 40 N*m");
    CHECK(tu_last(&beta, "tvd_saturated") == 1.0, "and says so");
    CHECK(tu_last(&beta, "energy_battery") > 1.2 * tu_last(&yaw, "energy_battery"),
          "battery energy %g J vs %g J", tu_last(&beta, "energy_battery"),
          tu_last(&yaw, "energy_battery"));
    /* R = 135 m, 60 km/h: within the limit, beta -> 0 (iii, 'without losses'). */
    tu_run b135 = tu_run_file("scenarios/hirano_r135_60kmh_beta0.json");
    CHECK(fabs(tu_last(&b135, "motor_control")) < 40.0, "R 135: within the motor limit");
    CHECK(fabs(tu_last(&b135, "beta")) < 1e-3, "R 135: beta near zero (%g)",
          tu_last(&b135, "beta"));
    tu_free(&beta);
    tu_free(&yaw);
    tu_free(&b135);
}

int main(void)
{
    pmsm_closed_form();
    efficiency_map();
    battery_energy();
    driving_resistance();
    hirano_losses();
    return tu_finish();
}
