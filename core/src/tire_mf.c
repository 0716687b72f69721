/* Magic Formula 5.2 / 6.1 / 6.2 force equations, pure functions of a tyre read
 * from a .tir file (core/src/tir.c). Equation numbers are those of
 * H. B. Pacejka, Tire and Vehicle Dynamics, 3rd ed. (2012), §4.3.2; the
 * inflation-pressure terms (PPX*, PPY*, QSY8) are MF 6.1's, from Besselink,
 * Schmeitz and Pacejka, Vehicle System Dynamics 48 sup. 1 (2010). Turn slip
 * is not modelled: every zeta factor is 1. ISO-W axes (physics.h). */
#include <math.h>

#include "fastmath.h"
#include "internal.h"

#define MF_EPS   1e-6 /* epsilon_x, epsilon_y of (4.E13), (4.E26): no 0/0 at zero load */
#define MF_A_MU  10.0 /* A_mu of (4.E8), the degressive friction scaling of MF 6.1 */
#define MF_SPEED 0.0  /* slip speed V_s in (4.E7): lambda_mu_V is not in the file set */

void tvsim_mf_defaults(tvsim_mf_tire *t)
{
    *t = (tvsim_mf_tire){0};
    t->version = TVSIM_MF_61;
    t->fittyp = 61;
    t->longvl = 16.7;
    t->unloaded_radius = 0.3;
    t->width = 0.2;
    t->rim_radius = 0.2;
    t->fnomin = 4000.0;
    t->nompres = 220000.0;
    t->inflpres = 220000.0;
    t->vertical_stiffness = 200000.0;
    t->lfzo = t->lcx = t->lmux = t->lex = t->lkx = t->lhx = t->lvx = 1.0;
    t->lcy = t->lmuy = t->ley = t->lky = t->lkyc = t->lhy = t->lvy = t->lgay = 1.0;
    t->lxal = t->lyka = t->lvyka = t->lmy = 1.0;
    t->lmuv = 0.0;
    t->pcx1 = 1.0;
    t->pcy1 = 1.0;
    t->pky2 = 1.0;
    t->pky4 = 2.0; /* MF 6.1 default; MF 5.2 has the 2 built in (4.E25) */
    t->rcx1 = 1.0;
    t->rcy1 = 1.0;
    t->qsy7 = 1.0; /* M_y proportional to F_z when absent */
}

/* Working quantities shared by the pure-slip equations at one load. */
typedef struct mf_load {
    double fz, fz0s, dfz, dpi, gs; /* F_z, F'_z0 (4.E1), df_z (4.E2), dp_i (4.E2b), gamma* */
    double lmux_s, lmuy_s;         /* lambda*_mu (4.E7) with road friction */
    double lmux_p, lmuy_p;         /* lambda'_mu (4.E8) */
} mf_load;

static double sgn(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

/* B x - E (B x - atan B x); E = 0 gives B x exactly without the inner atan. */
static double mf_phi(double B, double E, double x)
{
    double bx = B * x;
    return E == 0.0 ? bx : bx - E * (bx - tvsim__atan(bx));
}

static double mf_curve(double B, double C, double D, double E, double x)
{
    return D * tvsim__sin(C * tvsim__atan(mf_phi(B, E, x)));
}

static double mf_weight(double B, double C, double E, double x)
{
    return tvsim__cos(C * tvsim__atan(mf_phi(B, E, x)));
}

/* cos(atan(x)) = 1 / sqrt(1 + x^2), exactly in real arithmetic. */
static double cos_atan(double x)
{
    return 1.0 / sqrt(1.0 + x * x);
}

static mf_load mf_load_at(const tvsim_mf_tire *t, double fz, double gamma, double road_mu)
{
    mf_load l;
    l.fz = fz;
    l.fz0s = t->lfzo * t->fnomin;
    l.dfz = (fz - l.fz0s) / l.fz0s;
    /* MF 5.2 has no pressure dependence; 6.1 uses dp_i = (p_i - p_i0) / p_i0. */
    l.dpi = t->version == TVSIM_MF_52 ? 0.0 : (t->inflpres - t->nompres) / t->nompres;
    /* gamma* = sin(gamma) in 6.1 (4.E4); PAC2002 uses gamma_y = gamma LGAY. */
    l.gs = t->version == TVSIM_MF_52 ? gamma * t->lgay : tvsim__sin(gamma);
    l.lmux_s = t->lmux * road_mu / (1.0 + t->lmuv * MF_SPEED / t->longvl);
    l.lmuy_s = t->lmuy * road_mu / (1.0 + t->lmuv * MF_SPEED / t->longvl);
    if (t->version == TVSIM_MF_52) {
        l.lmux_p = l.lmux_s;
        l.lmuy_p = l.lmuy_s;
    } else {
        l.lmux_p = MF_A_MU * l.lmux_s / (1.0 + (MF_A_MU - 1.0) * l.lmux_s);
        l.lmuy_p = MF_A_MU * l.lmuy_s / (1.0 + (MF_A_MU - 1.0) * l.lmuy_s);
    }
    return l;
}

/* K_xkappa (4.E15) with the pressure factor of MF 6.1. */
static double mf_kxk(const tvsim_mf_tire *t, const mf_load *l)
{
    return l->fz * (t->pkx1 + t->pkx2 * l->dfz) * exp(t->pkx3 * l->dfz) *
           (1.0 + t->ppx1 * l->dpi + t->ppx2 * l->dpi * l->dpi) * t->lkx;
}

/* sin(2 atan(x)) = 2 x / (1 + x^2); x = inf (PKY2 = 0) gives 0 as the sine does. */
static double sin_2atan(double x)
{
    return isinf(x) ? 0.0 : 2.0 * x / (1.0 + x * x);
}

/* K_yalpha (4.E25): PKY4 = 2 and no PKY5 / PPY1 / PPY2 in MF 5.2. */
static double mf_kya(const tvsim_mf_tire *t, const mf_load *l)
{
    double g2 = l->gs * l->gs;
    if (t->version == TVSIM_MF_52)
        return t->pky1 * l->fz0s * sin_2atan(l->fz / (t->pky2 * l->fz0s)) *
               (1.0 - t->pky3 * fabs(l->gs)) * t->lky;
    return t->pky1 * l->fz0s * (1.0 + t->ppy1 * l->dpi) * (1.0 - t->pky3 * fabs(l->gs)) *
           tvsim__sin(t->pky4 * tvsim__atan(l->fz / ((t->pky2 + t->pky5 * g2) *
                                                     (1.0 + t->ppy2 * l->dpi) * l->fz0s))) *
           t->lky;
}

/* Pure longitudinal slip F_x0, (4.E9)-(4.E18). */
static double mf_fx0(const tvsim_mf_tire *t, const mf_load *l, double kappa)
{
    double shx = (t->phx1 + t->phx2 * l->dfz) * t->lhx;
    double kx = kappa + shx;
    double cx = t->pcx1 * t->lcx;
    double mux = (t->pdx1 + t->pdx2 * l->dfz) *
                 (1.0 + t->ppx3 * l->dpi + t->ppx4 * l->dpi * l->dpi) *
                 (1.0 - t->pdx3 * l->gs * l->gs) * l->lmux_s;
    double dx = mux * l->fz;
    double ex = (t->pex1 + t->pex2 * l->dfz + t->pex3 * l->dfz * l->dfz) *
                (1.0 - t->pex4 * sgn(kx)) * t->lex;
    if (ex > 1.0) ex = 1.0; /* E_x <= 1 (4.E14) */
    double bx = mf_kxk(t, l) / (cx * dx + MF_EPS);
    double svx = l->fz * (t->pvx1 + t->pvx2 * l->dfz) * t->lvx * l->lmux_p;
    return mf_curve(bx, cx, dx, ex, kx) + svx;
}

/* Pure lateral slip F_y0, (4.E19)-(4.E30); returns mu_y for (4.E67) too. */
static double mf_fy0(const tvsim_mf_tire *t, const mf_load *l, double alpha_star, double *muy_out)
{
    double g = l->gs, g2 = g * g;
    double kya = mf_kya(t, l);
    double svy, shy;
    double muy = (t->pdy1 + t->pdy2 * l->dfz) *
                 (1.0 + t->ppy3 * l->dpi + t->ppy4 * l->dpi * l->dpi) * (1.0 - t->pdy3 * g2) *
                 l->lmuy_s;
    if (t->version == TVSIM_MF_52) {
        /* PAC2002: camber enters S_Hy and S_Vy directly through PHY3, PVY3/4. */
        shy = (t->phy1 + t->phy2 * l->dfz) * t->lhy + t->phy3 * g;
        svy = l->fz * (t->pvy1 + t->pvy2 * l->dfz + (t->pvy3 + t->pvy4 * l->dfz) * g) * t->lvy *
              l->lmuy_p;
    } else {
        /* MF 6.1: (4.E28), (4.E29) with the camber stiffness K_ygamma0 (4.E30). */
        double svyg = l->fz * (t->pvy3 + t->pvy4 * l->dfz) * g * t->lkyc * l->lmuy_p;
        double kyg0 = l->fz * (t->pky6 + t->pky7 * l->dfz) * (1.0 + t->ppy5 * l->dpi) * t->lkyc;
        svy = l->fz * (t->pvy1 + t->pvy2 * l->dfz) * t->lvy * l->lmuy_p + svyg;
        shy = (t->phy1 + t->phy2 * l->dfz) * t->lhy + (kyg0 * g - svyg) / (kya + MF_EPS);
    }
    double ay = alpha_star + shy;
    double cy = t->pcy1 * t->lcy;
    double dy = muy * l->fz;
    double ey;
    if (t->version == TVSIM_MF_52)
        ey = (t->pey1 + t->pey2 * l->dfz) * (1.0 - (t->pey3 + t->pey4 * g) * sgn(ay)) * t->ley;
    else
        ey = (t->pey1 + t->pey2 * l->dfz) *
             (1.0 + t->pey5 * g2 - (t->pey3 + t->pey4 * g) * sgn(ay)) * t->ley;
    if (ey > 1.0) ey = 1.0; /* E_y <= 1 (4.E24) */
    /* B_y = K_ya / (C_y D_y + eps_y) (4.E26); the sign of K_ya carries the ISO-W sign. */
    double by = kya / (cy * dy + MF_EPS);
    if (muy_out) *muy_out = muy;
    return mf_curve(by, cy, dy, ey, ay) + svy;
}

void tvsim_mf_slip_stiffness(const tvsim_mf_tire *t, double fz, double gamma, double *kxk,
                             double *kya)
{
    mf_load l = mf_load_at(t, fz, gamma, 1.0);
    if (kxk) *kxk = mf_kxk(t, &l);
    if (kya) *kya = mf_kya(t, &l);
}

tvsim_tire_force tvsim_mf_forces(const tvsim_mf_tire *t, double kappa, double alpha, double gamma,
                                 double fz, double road_mu)
{
    /* alpha* = tan(alpha) sgn(V_cx), forward rolling (4.E3) */
    return tvsim__mf_forces_tan(t, kappa, tvsim__tan(alpha), gamma, fz, road_mu);
}

tvsim_tire_force tvsim__mf_forces_tan(const tvsim_mf_tire *t, double kappa, double alpha_star,
                                      double gamma, double fz, double road_mu)
{
    tvsim_tire_force f = {0.0, 0.0};
    if (!(fz > 0.0) || !(road_mu > 0.0)) return f; /* wheel lifted or no grip */
    mf_load l = mf_load_at(t, fz, gamma, road_mu);
    double g = l.gs, g2 = g * g;
    double muy;
    double fx0 = mf_fx0(t, &l, kappa);
    double fy0 = mf_fy0(t, &l, alpha_star, &muy);
    if (alpha_star == 0.0 && kappa == 0.0) {
        f.fx = fx0;
        f.fy = fy0;
        return f;
    }
    /* On the axes the weights below are exactly 1 (G(S_H) / G(S_H)), so F_x at
     * alpha = 0 is F_x0 and F_y at kappa = 0 is F_y0; only S_Vykappa adds a
     * kappa-induced side force at alpha = 0. */
    /* Combined slip, longitudinal: F_x = G_xalpha F_x0 (4.E50)-(4.E57). */
    double bxa = t->version == TVSIM_MF_52
                     ? t->rbx1 * cos_atan(t->rbx2 * kappa) * t->lxal
                     : (t->rbx1 + t->rbx3 * g2) * cos_atan(t->rbx2 * kappa) * t->lxal;
    double cxa = t->rcx1;
    double exa = t->rex1 + t->rex2 * l.dfz;
    if (exa > 1.0) exa = 1.0;
    double shxa = t->rhx1;
    double gxa = mf_weight(bxa, cxa, exa, alpha_star + shxa) / mf_weight(bxa, cxa, exa, shxa);
    /* Combined slip, lateral: F_y = G_ykappa F_y0 + S_Vykappa (4.E58)-(4.E67). */
    double dvyk =
        muy * fz * (t->rvy1 + t->rvy2 * l.dfz + t->rvy3 * g) * cos_atan(t->rvy4 * alpha_star);
    double svyk = dvyk * tvsim__sin(t->rvy5 * tvsim__atan(t->rvy6 * kappa)) * t->lvyka;
    double shyk = t->rhy1 + t->rhy2 * l.dfz;
    double byk =
        t->version == TVSIM_MF_52
            ? t->rby1 * cos_atan(t->rby2 * (alpha_star - t->rby3)) * t->lyka
            : (t->rby1 + t->rby4 * g2) * cos_atan(t->rby2 * (alpha_star - t->rby3)) * t->lyka;
    double cyk = t->rcy1;
    double eyk = t->rey1 + t->rey2 * l.dfz;
    if (eyk > 1.0) eyk = 1.0;
    double gyk = mf_weight(byk, cyk, eyk, kappa + shyk) / mf_weight(byk, cyk, eyk, shyk);
    f.fx = gxa * fx0;
    f.fy = gyk * fy0 + svyk;
    return f;
}

tvsim_tire_force tvsim_mf_forces_pure(const tvsim_mf_tire *t, double kappa, double alpha,
                                      double gamma, double fz, double road_mu)
{
    tvsim_tire_force f = {0.0, 0.0};
    if (!(fz > 0.0) || !(road_mu > 0.0)) return f;
    mf_load l = mf_load_at(t, fz, gamma, road_mu);
    f.fx = mf_fx0(t, &l, kappa);
    f.fy = mf_fy0(t, &l, tvsim__tan(alpha), NULL);
    return f;
}

double tvsim_mf_rolling_moment(const tvsim_mf_tire *t, double fz, double fx, double vx,
                               double gamma)
{
    if (!t->has_rolling || !(fz > 0.0)) return 0.0;
    /* MF 6.1 M_y (Besselink et al. 2010 eq. 13; Pacejka 4.E70 without pressure in 5.2). */
    double fz0 = t->fnomin;
    double v = vx / t->longvl;
    double c = t->qsy1 + t->qsy2 * fx / fz0 + t->qsy3 * fabs(v) + t->qsy4 * v * v * v * v +
               (t->qsy5 + t->qsy6 * fz / fz0) * gamma * gamma;
    double p = t->version == TVSIM_MF_52 ? 1.0 : pow(t->inflpres / t->nompres, t->qsy8);
    return fz0 * t->unloaded_radius * c * pow(fz / fz0, t->qsy7) * p * t->lmy;
}
