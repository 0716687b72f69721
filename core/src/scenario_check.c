/* Checks: the rules between members that no single row can state, and the
 * network's solvability, so that a scenario that parses also runs. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "driveline.h"
#include "scenario.h"

int tvsim__scenario_check_unused(tvsim__jv *jv, const cJSON *root, const tvsim_scenario *sc)
{
    const cJSON *d = cJSON_GetObjectItemCaseSensitive(root, "driveline");
    if (d && sc->body == TVSIM__BODY_SINGLE_TRACK)
        return tvsim__jv_fail(jv, "/driveline", "is not used by the single-track model");
    const cJSON *a = cJSON_GetObjectItemCaseSensitive(root, "actuators");
    if (a && cJSON_GetObjectItemCaseSensitive(a, "yaw_moment") &&
        sc->body != TVSIM__BODY_SINGLE_TRACK)
        return tvsim__jv_fail(jv, "/actuators/yaw_moment",
                              "is not used: a direct yaw moment acts only on the single-track "
                              "model (the two-track model makes it from the tyre forces)");
    const cJSON *p = d ? cJSON_GetObjectItemCaseSensitive(d, "params") : NULL;
    if (p && sc->mode == TVSIM__MODE_VEHICLE &&
        cJSON_GetObjectItemCaseSensitive(p, "final_drive_ratio"))
        return tvsim__jv_fail(jv, "/driveline/params/final_drive_ratio",
                              "is not used in vehicle mode: set /vehicle/motor/gear_ratio");
    static const char *const axle_key[2] = {"front", "rear"};
    for (int x = 0; d && x < 2; x++) {
        const cJSON *ax = cJSON_GetObjectItemCaseSensitive(d, axle_key[x]);
        const cJSON *ap = ax ? cJSON_GetObjectItemCaseSensitive(ax, "params") : NULL;
        if (ap && cJSON_GetObjectItemCaseSensitive(ap, "final_drive_ratio")) {
            char q[96];
            snprintf(q, sizeof q, "/driveline/%s/params/final_drive_ratio", axle_key[x]);
            return tvsim__jv_fail(jv, q,
                                  "is not used in vehicle mode: set /vehicle/motor/gear_ratio");
        }
    }
    const cJSON *ctl = cJSON_GetObjectItemCaseSensitive(root, "controller");
    if (ctl && sc->controller.mode != TVSIM__CTRL_OFF && sc->mechanism != TVSIM__MECH_IN_WHEEL) {
        int any = 0;
        for (int x = 0; x < 2; x++)
            for (int k = 0; k < 4; k++)
                any |= sc->axle_signals[x][k] >= 0;
        if (!any)
            return tvsim__jv_fail(jv, "/controller/mode",
                                  "is not used: this driveline has no actuator to make a yaw "
                                  "moment with (use \"off\", or a torque-vectoring mechanism)");
    }
    const cJSON *c = d ? cJSON_GetObjectItemCaseSensitive(d, "centre") : NULL;
    if (c && cJSON_GetObjectItemCaseSensitive(c, "inertia") &&
        sc->centre_type == TVSIM__CENTRE_COUPLING)
        return tvsim__jv_fail(jv, "/driveline/centre/inertia",
                              "is not used: a coupling has no centre case (the axle cases carry "
                              "the inertia)");
    if (c && cJSON_GetObjectItemCaseSensitive(c, "primary") &&
        sc->centre_type != TVSIM__CENTRE_COUPLING)
        return tvsim__jv_fail(jv, "/driveline/centre/primary",
                              "is not used: only a coupling has a primary axle");
    if (c && cJSON_GetObjectItemCaseSensitive(c, "front_share") &&
        sc->centre_type != TVSIM__CENTRE_DIFFERENTIAL)
        return tvsim__jv_fail(jv, "/driveline/centre/front_share",
                              "is not used: only a centre differential splits by a share");
    /* Built-in actuator inputs that no element of this driveline reads. */
    static const int only_if_used[] = {TVSIM__SIG_TV_BRAKE, TVSIM__SIG_K_F, TVSIM__SIG_K_FL,
                                       TVSIM__SIG_K_RL};
    for (size_t i = 0; a && i < sizeof only_if_used / sizeof only_if_used[0]; i++) {
        int sig = only_if_used[i], used = 0;
        if (!cJSON_GetObjectItemCaseSensitive(a, sc->signals[sig].name)) continue;
        for (int x = 0; x < 2; x++)
            for (int k = 0; k < 4; k++)
                used |= sc->axle_signals[x][k] == sig;
        if (sig != TVSIM__SIG_TV_BRAKE) used = sc->mechanism == TVSIM__MECH_IN_WHEEL;
        if (sc->mechanism == TVSIM__MECH_CUSTOM) used = 1; /* custom elements may read any input */
        if (!used) {
            char q[96];
            snprintf(q, sizeof q, "/actuators/%s", sc->signals[sig].name);
            return tvsim__jv_fail(jv, q, "is not used by this driveline (%s)",
                                  sig == TVSIM__SIG_TV_BRAKE ? "no NTU brake reads it; with two "
                                                               "NTU axles use front_/rear_tv_brake"
                                                             : "only in-wheel motors split by k");
        }
    }
    return 0;
}

/* The controller's live parameters as inputs, defaults from its definition. */
int tvsim__scenario_check_mechanism(tvsim__jv *jv, const char *path, tvsim__mechanism mech,
                                    const tvsim__mechanism_params *m)
{
    /* Magna: the clutch plate must overdrive the wheel (physics.md §2.2). */
    if (mech == TVSIM__MECH_MAGNA && !(m->u_clutch > m->u_diff)) {
        char q[300];
        tvsim__jv_join(q, sizeof q, path, "u_clutch");
        return tvsim__jv_fail(jv, q, "must exceed u_diff = %g (the clutch must overdrive), got %g",
                              m->u_diff, m->u_clutch);
    }
    return 0;
}

static void name_singular_link(const tvsim_scenario *sc, tvsim_error *err)
{
    if (sc->mechanism != TVSIM__MECH_CUSTOM || strstr(err->message, "singular") == NULL) return;
    int first = sc->mode == TVSIM__MODE_RIG ? 2 : 4; /* the wheel links come first */
    /* Motions with every massive link still: their non-zero entries are the
     * massless links the constraints leave free. */
    const tvsim__driveline_def *def = &sc->driveline;
    int n = def->n_links, m = 0;
    double a[TVSIM__MAX_ACTIVE_ROWS * TVSIM__MAX_LINKS] = {0}; /* on the stack: no shared state */
    double nsp[TVSIM__MAX_LINKS * TVSIM__MAX_LINKS];
    int free_link[TVSIM__MAX_LINKS] = {0};
    for (int r = 0; r < def->n_rows; r++, m++)
        for (int k = 0; k < def->rows[r].n_terms; k++)
            a[m * n + def->rows[r].link[k]] += def->rows[r].coef[k];
    for (int i = 0; i < n; i++)
        if (def->links[i].inertia > 0.0 && m < TVSIM__MAX_ACTIVE_ROWS) a[(m++) * n + i] = 1.0;
    int d = tvsim__nullspace(a, m, n, nsp, NULL);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < d; j++)
            free_link[i] |= fabs(nsp[i * d + j]) > 1e-12;
    for (int i = first; i < def->n_links; i++)
        if (sc->driveline.links[i].inertia == 0.0 && (free_link[i] || d == 0)) {
            char path[64];
            snprintf(path, sizeof path, "/driveline/links/%d/inertia", i - first);
            tvsim__fail(err, TVSIM_ESCENARIO, path,
                        "link '%s' has no inertia and is not fixed by the constraints: the "
                        "reduced inertia matrix is singular",
                        sc->driveline.links[i].name);
            return;
        }
}

int tvsim__scenario_check_network(const tvsim_scenario *sc, tvsim_error *err)
{
    tvsim__driveline *dl = calloc(1, sizeof *dl);
    if (!dl) return tvsim__fail(err, TVSIM_ENOMEM, NULL, "out of memory");
    int rc = tvsim__driveline_init(dl, &sc->driveline, err);
    tvsim__driveline_release(dl);
    free(dl);
    if (rc != TVSIM_OK) name_singular_link(sc, err);
    return rc;
}
