/* The channels outputs.c copies from the evaluation without its switch
 * (tvsim_session.out_copies): on every bundled scenario, half way through,
 * each copied channel holds the quantity its kind names, read here from the
 * evaluation and the state as the switch did, bit for bit; every channel is
 * either copied or computed, once. */
#include <nvector/nvector_serial.h>

#include "driveline.h"
#include "internal.h"
#include "session.h"
#include "testutil.h"

/* The value of a copied channel's kind, as the switch of outputs.c read it;
 * 0 with *known = 0 for the kinds that are computed. */
static double reference(const tvsim_session *s, const tvsim__channel *ch, const double *y,
                        const tvsim__eval *ev, int *known)
{
    const double *b = &y[s->i_body];
    const int two_track =
        s->sc->mode == TVSIM__MODE_VEHICLE && s->sc->body == TVSIM__BODY_TWO_TRACK;
    const int i = ch->index;
    *known = 1;
    switch (ch->source) {
    case TVSIM__CH_X:
        return b[0];
    case TVSIM__CH_Y:
        return b[1];
    case TVSIM__CH_PSI:
        return b[2];
    case TVSIM__CH_VX:
        *known = two_track;
        return two_track ? b[3] : 0.0;
    case TVSIM__CH_VY:
        *known = two_track;
        return two_track ? b[4] : 0.0;
    case TVSIM__CH_YAW_RATE:
        *known = two_track;
        return two_track ? b[5] : 0.0;
    case TVSIM__CH_YAW_RATE_REF:
        return ev->yaw_rate_ref;
    case TVSIM__CH_AX:
        return ev->ax;
    case TVSIM__CH_AY:
        return ev->ay;
    case TVSIM__CH_OMEGA_WHEEL:
        return y[s->i_omega + s->sc->driveline.wheel_link[i]];
    case TVSIM__CH_FX:
        return ev->fx[i];
    case TVSIM__CH_FY:
        return ev->fy[i];
    case TVSIM__CH_FZ:
        return ev->fz[i];
    case TVSIM__CH_KAPPA:
        return ev->kappa[i];
    case TVSIM__CH_ALPHA:
        return ev->alpha[i];
    case TVSIM__CH_LINK_OMEGA:
        return y[s->i_omega + i];
    case TVSIM__CH_ELEMENT:
        return ev->element_torque[i];
    case TVSIM__CH_POWER_DRIVE:
        return ev->p_work;
    case TVSIM__CH_POWER_LOSS:
        return ev->p_dissipated;
    case TVSIM__CH_ENERGY:
        return y[s->i_work];
    case TVSIM__CH_DISSIPATED:
        return y[s->i_work + 1];
    case TVSIM__CH_BATTERY_ENERGY:
        return y[s->i_work + 2];
    case TVSIM__CH_MOTOR_LOSS:
        return ev->p_motor_loss;
    case TVSIM__CH_MESH_LOSS:
        return ev->p_mesh_loss;
    case TVSIM__CH_P_ROLLING:
        return ev->p_rolling;
    case TVSIM__CH_P_AERO:
        return ev->p_aero;
    case TVSIM__CH_P_CORNERING:
        return ev->p_cornering;
    case TVSIM__CH_P_TIRE_LONG:
        return ev->p_tire_long;
    case TVSIM__CH_BATTERY_POWER:
        return ev->p_battery;
    case TVSIM__CH_MZ_DEMAND:
        return ev->yaw_moment_demand;
    default:
        *known = 0;
        return 0.0;
    }
}

static void check_scenario(const char *path, const char *name)
{
    tvsim_scenario *sc;
    tvsim_session *s;
    if (tu_open_file(path, name, &sc, &s) != 0) return;
    const int nc = s->n_channels;
    /* Every channel once: copied or computed. */
    int *seen = calloc((size_t)nc, sizeof *seen);
    for (int k = 0; k < s->n_out_copies; k++)
        seen[s->out_copies[k][0]]++;
    for (int k = 0; k < s->n_out_computed; k++)
        seen[s->out_computed[k]]++;
    int once = 1;
    for (int c = 0; c < nc; c++)
        once &= seen[c] == 1;
    CHECK(once, "%s: every channel copied or computed exactly once", name);
    CHECK(s->n_out_copies > 0, "%s: some channels copied (%d of %d)", name, s->n_out_copies, nc);
    free(seen);

    double *rows = malloc(sizeof(double) * (size_t)nc * TVSIM_SAMPLE_BUFFER);
    double t_half = 0.5 * tvsim_scenario_duration(sc);
    size_t got = 0;
    while (tvsim_session_time(s) < t_half &&
           tvsim_session_advance_read(s, t_half, rows, TVSIM_SAMPLE_BUFFER, &got) == TVSIM_OK)
        ;
    const double t = tvsim_session_time(s);
    const double *y = N_VGetArrayPointer(s->y);
    tvsim__eval ev;
    double tc[TVSIM__MAX_FRICTION] = {0}, lambda[TVSIM__MAX_ACTIVE_ROWS] = {0};
    tvsim__model_eval(s, t, y, &ev, NULL);
    tvsim__friction_stuck_torques(s, &ev, tc, lambda);
    double *out = malloc(sizeof(double) * (size_t)nc);
    tvsim__outputs_eval(s, t, y, &ev, tc, lambda, out); /* puts the stuck torques into ev */
    int checked = 0, wrong = 0;
    for (int c = 0; c < nc; c++) {
        int known = 0;
        double want = reference(s, &s->channels[c], y, &ev, &known);
        if (!known) continue;
        checked++;
        if (memcmp(&want, &out[c], sizeof want) != 0) {
            wrong++;
            CHECK(0, "%s: channel %s = %.17g, its quantity is %.17g", name, s->channels[c].name,
                  out[c], want);
        }
    }
    CHECK(wrong == 0 && checked == s->n_out_copies, "%s: %d copied channels checked of %d", name,
          checked, s->n_out_copies);
    free(out);
    free(rows);
    tvsim_session_free(s);
    tvsim_scenario_free(sc);
}

static void check_bundled(const char *path, const char *name, void *ctx)
{
    (void)ctx;
    check_scenario(path, name);
}

int main(void)
{
    int count = tu_each_bundled(check_bundled, NULL);
    CHECK(count >= 20, "bundled scenarios found (%d)", count);
    return tu_finish();
}
