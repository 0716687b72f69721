/* Tyre force models (physics.md §1b, §5). Pure functions. */
#include <math.h>

#include <string.h>

#include "fastmath.h"
#include "params.h"

/* Rolling resistance fades in over this wheel speed, rad/s (a smooth sign()). */
#define TVSIM__OMEGA_RR 0.5

tvsim_tire_params tvsim_default_tire_params(void)
{
    /* The tyre rows' defaults (param_rows.c): [H] Table 1's normalised CP. */
    tvsim_tire_params p;
    memset(&p, 0, sizeof p);
    tvsim__params_defaults(&tvsim__section_tire, -1, &p);
    return p;
}

/* D sin(C atan(phi)) at B x = bx (physics.md §1b); inline so that the
 * longitudinal and lateral curves of one tyre overlap. */
static inline double magic_formula_at(double bx, double C, double D, double E)
{
    /* E = 0 (the default longitudinal curve): bx - 0 (bx - atan bx) is bx
     * exactly, so the inner atan is not needed. */
    double phi = E == 0.0 ? bx : bx - E * (bx - tvsim__atan(bx));
    return D * tvsim__sin(C * tvsim__atan(phi));
}

double tvsim_magic_formula(double x, double B, double C, double D, double E)
{
    return magic_formula_at(B * x, C, D, E);
}

double tvsim_magic_formula_peak_argument(double C, double E)
{
    /* phi - E (phi - atan phi) = tan(pi / (2C)); the left side rises monotonically
     * in phi for E < 1, so bisection is safe. */
    if (C <= 1.0) return INFINITY; /* no interior peak: the curve rises to its asymptote */
    double target = tan(TVSIM__PI / (2.0 * C));
    double lo = 0.0, hi = 1.0;
    while (hi - E * (hi - atan(hi)) < target && hi < 1e6)
        hi *= 2.0;
    for (int i = 0; i < 200 && hi - lo > 1e-14 * hi; i++) {
        double mid = 0.5 * (lo + hi);
        if (mid - E * (mid - atan(mid)) < target)
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

void tvsim_tire_init(tvsim_tire *tire, const tvsim_tire_params *params)
{
    tire->params = *params;
    tire->peak_long = tvsim_magic_formula_peak_argument(params->shape_long, params->curvature_long);
    tire->peak_lat = tvsim_magic_formula_peak_argument(params->shape_lat, params->curvature_lat);
}

tvsim_tire_force tvsim_tire_forces(const tvsim_tire_params *params, double kappa, double alpha,
                                   double fz, double road_mu)
{
    tvsim_tire tire;
    tvsim_tire_init(&tire, params);
    return tvsim_tire_eval(&tire, kappa, alpha, fz, road_mu);
}

tvsim_tire_force tvsim_tire_eval(const tvsim_tire *t, double kappa, double alpha, double fz,
                                 double road_mu)
{
    return tvsim__tire_eval_slip(t, kappa, tvsim__tan(alpha), fz, road_mu);
}

/* tvsim_tire_eval() given slip_lat = tan(alpha) in place of alpha: the body has it without
 * a tan(atan()) where no relaxation state lies between (docs/tyres.md). */
tvsim_tire_force tvsim__tire_eval_slip(const tvsim_tire *t, double kappa, double slip_lat,
                                       double fz, double road_mu)
{
    const tvsim_tire_params *tire = &t->params;
    tvsim_tire_force f = {0.0, 0.0};
    if (fz <= 0.0) return f; /* wheel lifted */
    /* ISO-W slip angle = -alpha, tan(-alpha) = -slip_lat; F_x, F_y axes coincide
     * (docs/tyres.md). */
    if (tire->model == TVSIM_TIRE_MF_TIR)
        return tvsim__mf_forces_tan(&tire->mf, kappa, -slip_lat, 0.0, fz, road_mu);
    if (tire->model == TVSIM_TIRE_LINEAR) {
        f.fx = tire->longitudinal_stiffness * fz * kappa;
        f.fy = tire->cornering_stiffness * fz * slip_lat;
        return f;
    }
    /* Peak force D = mu F_z; B keeps the initial slope B C D = stiffness * F_z. */
    double d = tire->mu * road_mu * fz;
    if (d <= 0.0) return f;
    double bx = tire->longitudinal_stiffness * fz / (tire->shape_long * d);
    double by = tire->cornering_stiffness * fz / (tire->shape_lat * d);
    /* Combined slip: the slip vector normalised by each direction's peak slip
     * (B x at the peak, peak_*, over B; 1 / B where there is no interior peak);
     * each direction gets its share of the pure-slip force at the combined
     * magnitude, so |F| <= D on both axes (friction ellipse). At the combined
     * magnitude rho, B x = rho peak_*: no division on the way to the curve. */
    double px = isfinite(t->peak_long) ? t->peak_long : 1.0;
    double py = isfinite(t->peak_lat) ? t->peak_lat : 1.0;
    double nx = kappa * (bx / px);
    double ny = slip_lat * (by / py);
    double rho = sqrt(nx * nx + ny * ny);
    if (rho < 1e-12) {
        f.fx = tire->longitudinal_stiffness * fz * kappa;
        f.fy = tire->cornering_stiffness * fz * slip_lat;
        return f;
    }
    double inv_rho = 1.0 / rho;
    f.fx = (nx * inv_rho) * magic_formula_at(rho * px, tire->shape_long, d, tire->curvature_long);
    f.fy = (ny * inv_rho) * magic_formula_at(rho * py, tire->shape_lat, d, tire->curvature_lat);
    return f;
}

void tvsim_tire_curve(const tvsim_tire_params *params, double fz, double road_mu,
                      const double *kappa, const double *alpha, size_t n, double *fx, double *fy)
{
    tvsim_tire tire;
    tvsim_tire_init(&tire, params); /* the peak arguments once for the whole curve */
    for (size_t i = 0; i < n; i++) {
        tvsim_tire_force f = tvsim_tire_eval(&tire, kappa[i], alpha[i], fz, road_mu);
        fx[i] = f.fx;
        fy[i] = f.fy;
    }
}

tvsim_wheel_force tvsim_tire_wheel(const tvsim_tire *t, double kappa, double alpha, double fz,
                                   double road_mu, double omega, double vx)
{
    return tvsim__tire_wheel_slip(t, kappa, tvsim__tan(alpha), fz, road_mu, omega, vx);
}

tvsim_wheel_force tvsim__tire_wheel_slip(const tvsim_tire *t, double kappa, double slip_lat,
                                         double fz, double road_mu, double omega, double vx)
{
    const tvsim_tire_params *tp = &t->params;
    tvsim_tire_force f = tvsim__tire_eval_slip(t, kappa, slip_lat, fz, road_mu);
    tvsim_wheel_force w = {f.fx, f.fy, 0.0};
    double load = fz > 0.0 ? fz : 0.0;
    double moment = tp->model == TVSIM_TIRE_MF_TIR && tp->mf.has_rolling
                        ? tvsim_mf_rolling_moment(&tp->mf, load, f.fx, vx, 0.0)
                        : tp->rolling_resistance * load * tp->radius;
    w.rolling_moment = moment * tanh(omega / TVSIM__OMEGA_RR);
    return w;
}
