/* libtvsim physics modules as pure functions of explicit state.
 *
 * These are what the session's right-hand side calls; they are public so that
 * tests (and users) can check each model on its own against closed forms.
 * Units are SI; references are to docs/physics.md.
 */
#ifndef TVSIM_PHYSICS_H
#define TVSIM_PHYSICS_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------------------
 * Tyres (physics.md §1b, §5): Pacejka Magic Formula with combined slip, or
 * linear. Stiffnesses are normalised by the normal load, so they scale with
 * F_z ([K] eqs. 11-14, [H] "normalized CP").
 * ------------------------------------------------------------------------- */

typedef enum tvsim_tire_model {
    TVSIM_TIRE_MAGIC_FORMULA = 0, /* Pacejka MF, friction-ellipse combined slip */
    TVSIM_TIRE_LINEAR = 1,        /* F = stiffness * F_z * slip, no saturation */
    TVSIM_TIRE_MF_TIR = 2         /* Magic Formula 5.2/6.1/6.2 of a .tir file (below) */
} tvsim_tire_model;

typedef struct tvsim_tire_force {
    double fx; /* longitudinal force in the wheel frame, N (forward +) */
    double fy; /* lateral force in the wheel frame, N (left +) */
} tvsim_tire_force;

/* ---------------------------------------------------------------------------
 * Magic Formula tyres from TYDEX/TNO .tir property files (docs/tyres.md):
 * MF 5.2 (PAC2002, FITTYP 6 or 21), MF 6.1 (FITTYP 61) and MF 6.2 (FITTYP 62).
 * Equations: H. B. Pacejka, Tire and Vehicle Dynamics, 3rd ed. (2012), §4.3.2
 * eqs. (4.E1)-(4.E67), and I. J. M. Besselink, A. J. C. Schmeitz, H. B. Pacejka,
 * "An improved Magic Formula/Swift tyre model that can handle inflation pressure
 * changes", Vehicle System Dynamics 48 sup. 1 (2010) for the MF 6.1 pressure
 * terms. Turn slip is not modelled (all zeta factors are 1).
 *
 * Axes and signs are TYDEX ISO-W, so a file's coefficients apply as written:
 * x forward, y left, z up; kappa = (omega r - v_x) / |v_x|; the slip angle
 * alpha = atan(v_y / |v_x|) of the wheel centre (v_y positive to the left), so
 * with the usual PKY1 < 0 a positive alpha gives a negative F_y. Camber gamma
 * is the inclination about the ISO-W x axis (rad); the planar body passes 0.
 * Every coefficient below has the .tir keyword of its name in upper case; all
 * values are SI after the reader's [UNITS] conversion.
 * ------------------------------------------------------------------------- */

typedef enum tvsim_mf_version {
    TVSIM_MF_52 = 52, /* PAC2002 / MF-Tyre 5.2: no pressure terms */
    TVSIM_MF_61 = 61, /* MF 6.1: inflation pressure, revised camber terms */
    TVSIM_MF_62 = 62  /* MF 6.2: the force equations of 6.1 */
} tvsim_mf_version;

#define TVSIM_MF_MAX_DEFAULTED 192

typedef struct tvsim_mf_tire {
    tvsim_mf_version version;
    int fittyp; /* FITTYP as written in the file */
    /* [MODEL], [DIMENSION], [OPERATING_CONDITIONS], [VERTICAL] */
    double longvl;             /* reference speed V0, m/s */
    double unloaded_radius;    /* R0, m */
    double width;              /* m */
    double rim_radius;         /* m */
    double fnomin;             /* nominal load F_z0, N */
    double nompres;            /* nominal inflation pressure p_i0, Pa */
    double inflpres;           /* inflation pressure p_i, Pa (6.1+) */
    double vertical_stiffness; /* N/m */
    /* [SCALING_COEFFICIENTS], lambda factors, 1 */
    double lfzo, lcx, lmux, lex, lkx, lhx, lvx, lcy, lmuy, ley, lky, lkyc, lhy, lvy, lgay;
    double lxal, lyka, lvyka, lmy, lmuv;
    /* [LONGITUDINAL_COEFFICIENTS] */
    double pcx1, pdx1, pdx2, pdx3, pex1, pex2, pex3, pex4, pkx1, pkx2, pkx3, phx1, phx2;
    double pvx1, pvx2, ppx1, ppx2, ppx3, ppx4, rbx1, rbx2, rbx3, rcx1, rex1, rex2, rhx1;
    /* [LATERAL_COEFFICIENTS] */
    double pcy1, pdy1, pdy2, pdy3, pey1, pey2, pey3, pey4, pey5, pky1, pky2, pky3, pky4, pky5;
    double pky6, pky7, phy1, phy2, phy3, pvy1, pvy2, pvy3, pvy4, ppy1, ppy2, ppy3, ppy4, ppy5;
    double rby1, rby2, rby3, rby4, rcy1, rey1, rey2, rhy1, rhy2, rvy1, rvy2, rvy3, rvy4, rvy5, rvy6;
    /* [ROLLING_COEFFICIENTS] */
    double qsy1, qsy2, qsy3, qsy4, qsy5, qsy6, qsy7, qsy8;
    int has_rolling; /* the file gives QSY1: rolling resistance comes from the tyre */
    /* Optional keywords the file left out and that took the standard's default,
     * as upper-case .tir keywords (static strings). */
    int n_defaulted;
    const char *defaulted[TVSIM_MF_MAX_DEFAULTED];
} tvsim_mf_tire;

/* A tyre with every coefficient at its default (scaling factors 1, shape
 * factors as in the MF 6.1 documentation, the rest 0) and no required values. */
void tvsim_mf_defaults(tvsim_mf_tire *tire);

/* Slip stiffnesses at load fz (N), camber gamma (rad), friction scale road_mu:
 * K_xkappa = dF_x0/dkappa (N) and K_yalpha = dF_y0/dalpha (N/rad) at zero slip,
 * eqs. (4.E15) and (4.E25). */
void tvsim_mf_slip_stiffness(const tvsim_mf_tire *tire, double fz, double gamma, double *kxk,
                             double *kya);

/* Forces (N) at longitudinal slip kappa (1), slip angle alpha (rad), camber
 * gamma (rad), load fz (N), in TYDEX ISO-W. road_mu (1) scales LMUX and LMUY
 * (the documented way to model road friction). Pure slip when kappa or alpha
 * is 0, combined slip (eqs. 4.E50-4.E67) otherwise. fz <= 0 gives no force. */
tvsim_tire_force tvsim_mf_forces(const tvsim_mf_tire *tire, double kappa, double alpha,
                                 double gamma, double fz, double road_mu);

/* The pure-slip forces F_x0(kappa) and F_y0(alpha) (4.E9-4.E30) side by side,
 * each as if the other slip were zero: what `tvsim tire` prints on the axes.
 * tvsim_mf_forces() equals it in F_x at alpha = 0 and in F_y at kappa = 0. */
tvsim_tire_force tvsim_mf_forces_pure(const tvsim_mf_tire *tire, double kappa, double alpha,
                                      double gamma, double fz, double road_mu);

/* Rolling-resistance moment magnitude (N*m, >= 0 when it opposes rolling) at
 * load fz (N), longitudinal force fx (N), forward speed vx (m/s), camber gamma
 * (rad): the MF 6.1 M_y (QSY1..QSY8); 0 when the file has no QSY1. */
double tvsim_mf_rolling_moment(const tvsim_mf_tire *tire, double fz, double fx, double vx,
                               double gamma);

typedef struct tvsim_tire_params {
    tvsim_tire_model model;
    double cornering_stiffness;    /* dF_y/d(alpha) per unit F_z at zero slip, 1/rad */
    double longitudinal_stiffness; /* dF_x/d(kappa) per unit F_z at zero slip, 1 */
    double mu;                     /* peak friction coefficient on a mu = 1 road, 1 */
    double shape_lat;              /* MF shape factor C_y, 1 (> 1 gives a peak) */
    double curvature_lat;          /* MF curvature factor E_y, 1 (< 1) */
    double shape_long;             /* MF shape factor C_x, 1 */
    double curvature_long;         /* MF curvature factor E_x, 1 */
    double relaxation_lat;         /* lateral relaxation length, m (0: none) */
    double relaxation_long;        /* longitudinal relaxation length, m (0: none) */
    double radius;                 /* effective rolling radius, m */
    double rolling_resistance;     /* rolling resistance coefficient mu_r, 1 */
    /* TVSIM_TIRE_MF_TIR: the tyre read from the .tir file. Its UNLOADED_RADIUS
     * is radius, its K_xkappa and K_yalpha at FNOMIN per unit load are the two
     * stiffnesses above (for the linear reference), and its QSY* (when given)
     * replace rolling_resistance; mu, shape_* and curvature_* are not used. */
    tvsim_mf_tire mf;
} tvsim_tire_params;

/* A passenger-car tyre: 16.1 /rad cornering stiffness ([H] Table 1), mu 1.0. */
tvsim_tire_params tvsim_default_tire_params(void);

/* The pure-slip Magic Formula y = D sin(C atan(B x - E (B x - atan(B x)))). */
double tvsim_magic_formula(double x, double B, double C, double D, double E);

/* B*x at the MF peak for shape C (> 1) and curvature E (< 1): the root of
 * C atan(phi - E (phi - atan(phi))) = pi/2. Depends on C and E only. */
double tvsim_magic_formula_peak_argument(double C, double E);

/* Tyre forces for longitudinal slip kappa (1), slip angle alpha (rad, positive
 * gives positive F_y), normal load fz (N) and road friction road_mu (1).
 * Magic Formula: D = mu * road_mu * F_z, B from the normalised stiffness, and
 * combined slip by the normalised slip vector, so |F| stays inside the
 * friction ellipse (D_x, D_y). */
tvsim_tire_force tvsim_tire_forces(const tvsim_tire_params *tire, double kappa, double alpha,
                                   double fz, double road_mu);

/* A tyre with its Magic Formula peak arguments worked out once, for the
 * right-hand side (tvsim_tire_forces() recomputes them on every call). */
typedef struct tvsim_tire {
    tvsim_tire_params params;
    double peak_long; /* B_x * kappa at the F_x peak */
    double peak_lat;  /* B_y * tan(alpha) at the F_y peak */
} tvsim_tire;

void tvsim_tire_init(tvsim_tire *tire, const tvsim_tire_params *params);
tvsim_tire_force tvsim_tire_eval(const tvsim_tire *tire, double kappa, double alpha, double fz,
                                 double road_mu);

/* A tyre's curve: the forces at n slip points (kappa[i], alpha[i]) at one load
 * fz (N) and road friction road_mu, with tvsim_tire_eval(), the call the body
 * makes: alpha is the body's slip angle (positive gives F_y > 0; a .tir tyre
 * is evaluated at the ISO-W angle -alpha) and combined slip applies wherever
 * both slips are non-zero. fx and fy (N) receive n values each. Pure: the
 * result depends on the arguments only (docs/tyres.md "Curves"). */
void tvsim_tire_curve(const tvsim_tire_params *tire, double fz, double road_mu, const double *kappa,
                      const double *alpha, size_t n, double *fx, double *fy);

/* What a tyre does to its wheel and the body, in one call: F_x, F_y in the
 * wheel frame (N; the body's slip angle alpha, positive gives F_y > 0 with the
 * simple tyres) and the rolling-resistance moment (N*m) against the wheel's
 * rotation, faded in as tanh(omega / 0.5 rad/s). omega is the wheel speed
 * (rad/s), vx the wheel centre's forward speed (m/s). A .tir tyre is evaluated
 * at the ISO-W slip angle -alpha (docs/tyres.md "Signs and axes"), with its
 * own M_y when the file has QSY1; otherwise M_rr = mu_r F_z r. */
typedef struct tvsim_wheel_force {
    double fx, fy;         /* N */
    double rolling_moment; /* N*m, signed like omega: it opposes the rotation */
} tvsim_wheel_force;

tvsim_wheel_force tvsim_tire_wheel(const tvsim_tire *tire, double kappa, double alpha, double fz,
                                   double road_mu, double omega, double vx);

/* ---------------------------------------------------------------------------
 * Linear single-track (bicycle) model, physics.md §4.6 eq. (13)
 * ------------------------------------------------------------------------- */

typedef struct tvsim_single_track {
    double mass;        /* M, kg */
    double yaw_inertia; /* I_z, kg*m^2 */
    double a_front;     /* CG to front axle a_f, m */
    double a_rear;      /* CG to rear axle a_r, m */
    double c_front;     /* front axle cornering stiffness cf, N/rad */
    double c_rear;      /* rear axle cornering stiffness cr, N/rad */
} tvsim_single_track;

/* d(beta)/dt (rad/s) and d(gamma)/dt (rad/s^2) at speed v (m/s), sideslip
 * beta (rad), yaw rate gamma (rad/s), steer delta_f, delta_r (rad) and a direct
 * yaw moment n_z (N*m, positive turns left). */
void tvsim_single_track_derivatives(const tvsim_single_track *st, double v, double beta,
                                    double gamma, double delta_f, double delta_r, double n_z,
                                    double *dbeta, double *dgamma);

/* Stability factor K (s^2/m^2): gamma_ss = v * delta / (l * (1 + K v^2)).
 * K = -M (a_f cf - a_r cr) / (l^2 cf cr); K > 0 is understeer. */
double tvsim_single_track_stability_factor(const tvsim_single_track *st);

/* Understeer gradient (rad per m/s^2): delta = l/R + gradient * a_y, = K * l. */
double tvsim_single_track_understeer_gradient(const tvsim_single_track *st);

/* Steady-state yaw rate (rad/s) and sideslip (rad) for front steer delta (rad)
 * at speed v (m/s), no yaw moment. */
void tvsim_single_track_steady_state(const tvsim_single_track *st, double v, double delta,
                                     double *gamma, double *beta);

/* ---------------------------------------------------------------------------
 * Motor and inverter losses (physics.md §4.4, [H] eqs. 7-12)
 * ------------------------------------------------------------------------- */

/* A surface PMSM with iron-loss resistance, run at i_od = 0 (no flux
 * weakening), in steady state (the d/dt terms of eq. 10 vanish). */
typedef struct tvsim_pmsm {
    double pole_pairs;      /* p_n, 1 */
    double flux;            /* psi_a, permanent-magnet flux linkage, Wb */
    double resistance;      /* R_a, phase resistance, ohm */
    double inductance_q;    /* L_q, H */
    double iron_resistance; /* R_c, iron-loss resistance, ohm */
    double inverter_drop;   /* kappa in L_Inv = kappa I_a (eq. 12), V */
} tvsim_pmsm;

typedef struct tvsim_motor_losses {
    double copper;   /* L_Cu = R_a (i_d^2 + i_q^2), W (eq. 7) */
    double iron;     /* L_Fe = (v_od^2 + v_oq^2) / R_c, W (eq. 8) */
    double inverter; /* L_Inv = kappa I_a, W (eq. 12) */
    double current;  /* I_a, A */
} tvsim_motor_losses;

/* Losses at rotor torque (N*m) and rotor speed (rad/s): i_oq = T / (p_n psi_a)
 * (the torque equation with i_od = 0), eq. (11) for v_o, eq. (9) for the total
 * currents. */
tvsim_motor_losses tvsim_pmsm_losses(const tvsim_pmsm *motor, double torque, double speed);

#ifdef __cplusplus
}
#endif

#endif /* TVSIM_PHYSICS_H */
