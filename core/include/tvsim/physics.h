/* libtvsim physics modules as pure functions of explicit state.
 *
 * These are what the session's right-hand side calls; they are public so that
 * tests (and users) can check each model on its own against closed forms.
 * Units are SI; references are to docs/physics.md.
 */
#ifndef TVSIM_PHYSICS_H
#define TVSIM_PHYSICS_H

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
    TVSIM_TIRE_LINEAR = 1         /* F = stiffness * F_z * slip, no saturation */
} tvsim_tire_model;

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
} tvsim_tire_params;

/* A passenger-car tyre: 16.1 /rad cornering stiffness ([H] Table 1), mu 1.0. */
tvsim_tire_params tvsim_default_tire_params(void);

/* The pure-slip Magic Formula y = D sin(C atan(B x - E (B x - atan(B x)))). */
double tvsim_magic_formula(double x, double B, double C, double D, double E);

/* B*x at the MF peak for shape C (> 1) and curvature E (< 1): the root of
 * C atan(phi - E (phi - atan(phi))) = pi/2. Depends on C and E only. */
double tvsim_magic_formula_peak_argument(double C, double E);

typedef struct tvsim_tire_force {
    double fx; /* longitudinal force in the wheel frame, N (forward +) */
    double fy; /* lateral force in the wheel frame, N (left +) */
} tvsim_tire_force;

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
