/* Motor and inverter losses (physics.md §4.4): the PMSM model of [H] eqs.
 * (7)-(12), or an efficiency map. Pure functions. */
#include <math.h>

#include "internal.h"

tvsim_motor_losses tvsim_pmsm_losses(const tvsim_pmsm *m, double torque, double speed)
{
    tvsim_motor_losses l = {0, 0, 0, 0};
    double we = m->pole_pairs * speed;               /* electrical speed, rad/s */
    double ioq = torque / (m->pole_pairs * m->flux); /* T = p_n psi_a i_oq at i_od = 0 */
    double vod = -we * m->inductance_q * ioq, voq = we * m->flux; /* eq. (11) */
    double id = vod / m->iron_resistance;                         /* eq. (9): i_d = i_od + i_cd */
    double iq = ioq + voq / m->iron_resistance;
    l.copper = m->resistance * (id * id + iq * iq);        /* eq. (7) */
    l.iron = (vod * vod + voq * voq) / m->iron_resistance; /* eq. (8) */
    l.current = sqrt(id * id + iq * iq);
    l.inverter = m->inverter_drop * l.current; /* eq. (12) */
    return l;
}

double tvsim__map_efficiency(const tvsim__efficiency_map *map, double speed, double torque)
{
    /* Bilinear in (|speed|, |torque|), clamped to the grid. */
    double w = fabs(speed), t = fabs(torque);
    size_t i = 0, j = 0;
    while (i + 2 < map->n_speed && map->speed[i + 1] < w)
        i++;
    while (j + 2 < map->n_torque && map->torque[j + 1] < t)
        j++;
    double u = map->n_speed > 1 ? (w - map->speed[i]) / (map->speed[i + 1] - map->speed[i]) : 0.0;
    double v =
        map->n_torque > 1 ? (t - map->torque[j]) / (map->torque[j + 1] - map->torque[j]) : 0.0;
    u = u < 0 ? 0 : u > 1 ? 1 : u;
    v = v < 0 ? 0 : v > 1 ? 1 : v;
    size_t nt = map->n_torque;
    size_t i1 = map->n_speed > 1 ? i + 1 : i, j1 = nt > 1 ? j + 1 : j;
    double e00 = map->efficiency[i * nt + j], e01 = map->efficiency[i * nt + j1];
    double e10 = map->efficiency[i1 * nt + j], e11 = map->efficiency[i1 * nt + j1];
    return (1 - u) * ((1 - v) * e00 + v * e01) + u * ((1 - v) * e10 + v * e11);
}

double tvsim__motor_loss(const tvsim__motor_def *m, double torque, double speed)
{
    switch (m->loss_model) {
    case TVSIM__LOSS_PMSM: {
        tvsim_motor_losses l = tvsim_pmsm_losses(&m->pmsm, torque, speed);
        return l.copper + l.iron + l.inverter;
    }
    case TVSIM__LOSS_MAP: {
        /* Motoring draws P / eta, generating returns P * eta (eta from the map). */
        double eta = tvsim__map_efficiency(&m->map, speed, torque), p = torque * speed;
        if (eta <= 0.0) return 0.0;
        return p >= 0 ? p * (1.0 / eta - 1.0) : -p * (1.0 - eta);
    }
    default:
        return 0.0;
    }
}
