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

/* One wheel of the Magic Formula (TVSIM_TIRE_MAGIC_FORMULA) up to its two
 * curves: either the force is already known (done: lifted, no grip, or below
 * the smallest combined slip), or it is wx D sin(C_x atan(phi(ax))) and
 * wy D sin(C_y atan(phi(ay))). */
typedef struct mf_wheel {
    int done;
    tvsim_tire_force f;
    double d, wx, wy, ax, ay;
} mf_wheel;

static inline mf_wheel mf_wheel_setup(const tvsim_tire *t, double kappa, double slip_lat, double fz,
                                      double road_mu)
{
    const tvsim_tire_params *tire = &t->params;
    mf_wheel w = {1, {0.0, 0.0}, 0.0, 0.0, 0.0, 0.0, 0.0};
    if (fz <= 0.0) return w; /* wheel lifted */
    /* Peak force D = mu F_z; B keeps the initial slope B C D = stiffness * F_z. */
    double d = tire->mu * road_mu * fz;
    if (d <= 0.0) return w;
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
        w.f.fx = tire->longitudinal_stiffness * fz * kappa;
        w.f.fy = tire->cornering_stiffness * fz * slip_lat;
        return w;
    }
    double inv_rho = 1.0 / rho;
    w.done = 0;
    w.d = d;
    w.wx = nx * inv_rho;
    w.wy = ny * inv_rho;
    w.ax = rho * px;
    w.ay = rho * py;
    return w;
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
    mf_wheel w = mf_wheel_setup(t, kappa, slip_lat, fz, road_mu);
    if (w.done) return w.f;
    f.fx = w.wx * magic_formula_at(w.ax, tire->shape_long, w.d, tire->curvature_long);
    f.fy = w.wy * magic_formula_at(w.ay, tire->shape_lat, w.d, tire->curvature_lat);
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

/* The rolling resistance moment, faded in over |omega| < OMEGA_RR. */
static inline double rolling_moment(const tvsim_tire_params *tp, double fz, double fx, double omega,
                                    double vx)
{
    double load = fz > 0.0 ? fz : 0.0;
    double moment = tp->model == TVSIM_TIRE_MF_TIR && tp->mf.has_rolling
                        ? tvsim_mf_rolling_moment(&tp->mf, load, fx, vx, 0.0)
                        : tp->rolling_resistance * load * tp->radius;
    return moment * tanh(omega / TVSIM__OMEGA_RR);
}

tvsim_wheel_force tvsim__tire_wheel_slip(const tvsim_tire *t, double kappa, double slip_lat,
                                         double fz, double road_mu, double omega, double vx)
{
    tvsim_tire_force f = tvsim__tire_eval_slip(t, kappa, slip_lat, fz, road_mu);
    tvsim_wheel_force w = {f.fx, f.fy, rolling_moment(&t->params, fz, f.fx, omega, vx)};
    return w;
}

void tvsim__tire_wheels4(const tvsim_tire *const tires[4], const double kappa[4],
                         const double slip_lat[4], const double fz[4], const double road_mu[4],
                         const double omega[4], const double vx[4], tvsim_wheel_force out[4])
{
    for (int i = 0; i < 4; i++)
        if (tires[i]->params.model != TVSIM_TIRE_MAGIC_FORMULA) {
            for (int j = 0; j < 4; j++)
                out[j] = tvsim__tire_wheel_slip(tires[j], kappa[j], slip_lat[j], fz[j], road_mu[j],
                                                omega[j], vx[j]);
            return;
        }
    /* Stage by stage over the eight curves (x and y of four wheels): each
     * stage's eight atan or sin are independent, so they overlap in the
     * processor where one wheel after another would be one long chain. The
     * operations are those of tvsim__tire_eval_slip(), so the forces are the
     * same to the bit. */
    mf_wheel w[4];
    double arg[8], c[8], e[8], th[8];
    for (int i = 0; i < 4; i++) {
        const tvsim_tire_params *p = &tires[i]->params;
        w[i] = mf_wheel_setup(tires[i], kappa[i], slip_lat[i], fz[i], road_mu[i]);
        arg[2 * i] = w[i].done ? 0.0 : w[i].ax;
        arg[2 * i + 1] = w[i].done ? 0.0 : w[i].ay;
        c[2 * i] = p->shape_long;
        c[2 * i + 1] = p->shape_lat;
        e[2 * i] = p->curvature_long;
        e[2 * i + 1] = p->curvature_lat;
    }
    for (int k = 0; k < 8; k++) /* phi = B x - E (B x - atan B x), B x when E = 0 */
        th[k] = e[k] == 0.0 ? arg[k] : arg[k] - e[k] * (arg[k] - tvsim__atan(arg[k]));
    for (int k = 0; k < 8; k++)
        th[k] = tvsim__atan(th[k]);
    for (int k = 0; k < 8; k++)
        th[k] = tvsim__sin(c[k] * th[k]);
    for (int i = 0; i < 4; i++) {
        tvsim_tire_force f = w[i].f;
        if (!w[i].done) {
            f.fx = w[i].wx * (w[i].d * th[2 * i]);
            f.fy = w[i].wy * (w[i].d * th[2 * i + 1]);
        }
        out[i].fx = f.fx;
        out[i].fy = f.fy;
        out[i].rolling_moment = rolling_moment(&tires[i]->params, fz[i], f.fx, omega[i], vx[i]);
    }
}
