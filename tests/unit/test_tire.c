/* Tyres (physics.md §1b): Magic Formula pure-slip peak and initial slope match
 * the coefficients, combined slip stays inside the friction circle, and the
 * linear tyre is linear. */
#include "testutil.h"
#include "tvsim/physics.h"

static void pure_slip(void)
{
    tvsim_tire_params p = tvsim_default_tire_params();
    double fz = 4000.0, mu_road = 0.8;
    double d = p.mu * mu_road * fz;
    /* Initial slope B C D = normalised stiffness * F_z, on both axes. */
    double h = 1e-7;
    tvsim_tire_force fx = tvsim_tire_forces(&p, h, 0.0, fz, mu_road);
    tvsim_tire_force fy = tvsim_tire_forces(&p, 0.0, h, fz, mu_road);
    CHECK_REL(fx.fx / h, p.longitudinal_stiffness * fz, 1e-5, "dFx/dkappa at 0");
    CHECK_REL(fy.fy / h, p.cornering_stiffness * fz, 1e-5, "dFy/dalpha at 0");
    CHECK_NEAR(fx.fy, 0.0, 1e-12, "no lateral force in pure longitudinal slip");
    /* The peak is D, reached at x = peak_argument / B. */
    double peak_x = 0.0, peak_y = 0.0, at_x = 0.0;
    for (int i = 1; i <= 20000; i++) {
        double k = i * 1e-4;
        double f1 = tvsim_tire_forces(&p, k, 0.0, fz, mu_road).fx;
        double f2 = tvsim_tire_forces(&p, 0.0, atan(k), fz, mu_road).fy;
        if (f1 > peak_x) {
            peak_x = f1;
            at_x = k;
        }
        if (f2 > peak_y) peak_y = f2;
    }
    CHECK_REL(peak_x, d, 1e-6, "longitudinal peak = D = mu F_z");
    CHECK_REL(peak_y, d, 1e-6, "lateral peak = D = mu F_z");
    double bx = p.longitudinal_stiffness * fz / (p.shape_long * d);
    CHECK_NEAR(at_x, tvsim_magic_formula_peak_argument(p.shape_long, p.curvature_long) / bx, 2e-4,
               "peak slip from the coefficients");
    /* The raw formula: y(x) = D sin(C atan(Bx - E(Bx - atan Bx))). */
    CHECK_NEAR(tvsim_magic_formula(0.1, 10, 1.3, 1000, 0.0), 1000 * sin(1.3 * atan(1.0)), 1e-9,
               "magic formula value");
    CHECK_NEAR(tvsim_magic_formula(-0.1, 10, 1.3, 1000, 0.2),
               -tvsim_magic_formula(0.1, 10, 1.3, 1000, 0.2), 1e-9, "magic formula is odd");
    /* Peak argument: C atan(phi - E(phi - atan phi)) = pi/2. */
    double phi = tvsim_magic_formula_peak_argument(1.3, -0.5);
    CHECK_NEAR(1.3 * atan(phi + 0.5 * (phi - atan(phi))), 3.14159265358979 / 2, 1e-9,
               "peak argument");
}

static void combined_slip(void)
{
    tvsim_tire_params p = tvsim_default_tire_params();
    double fz = 5000.0;
    int inside = 1, both_nonzero = 1;
    double worst = 0.0;
    for (int i = -40; i <= 40; i++)
        for (int j = -40; j <= 40; j++) {
            double kappa = i * 0.025, alpha = j * 0.0125;
            tvsim_tire_force f = tvsim_tire_forces(&p, kappa, alpha, fz, 1.0);
            double mag = hypot(f.fx, f.fy);
            worst = fmax(worst, mag / (p.mu * fz));
            if (mag > p.mu * fz * (1.0 + 1e-12)) inside = 0;
            if (i && j && (f.fx * kappa <= 0 || f.fy * alpha <= 0)) both_nonzero = 0;
        }
    CHECK(inside, "combined force inside the friction circle (worst |F|/muFz = %.15g)", worst);
    CHECK(both_nonzero, "combined forces follow the signs of their slips");
    /* Combined slip reduces each component below its pure-slip value. */
    tvsim_tire_force pure = tvsim_tire_forces(&p, 0.0, 0.05, fz, 1.0);
    tvsim_tire_force comb = tvsim_tire_forces(&p, 0.1, 0.05, fz, 1.0);
    CHECK(comb.fy < pure.fy, "longitudinal slip reduces the lateral force (%g < %g)", comb.fy,
          pure.fy);
    CHECK(worst > 0.99, "the circle is reached at large slip (%g)", worst);
    tvsim_tire_force none = tvsim_tire_forces(&p, 0.1, 0.1, 0.0, 1.0);
    CHECK(none.fx == 0.0 && none.fy == 0.0, "a lifted wheel has no force");
}

static void linear(void)
{
    tvsim_tire_params p = tvsim_default_tire_params();
    p.model = TVSIM_TIRE_LINEAR;
    tvsim_tire_force f = tvsim_tire_forces(&p, 0.02, 0.01, 3000.0, 0.5);
    CHECK_REL(f.fx, p.longitudinal_stiffness * 3000.0 * 0.02, 1e-12, "linear Fx");
    CHECK_REL(f.fy, p.cornering_stiffness * 3000.0 * tan(0.01), 1e-12, "linear Fy");
}

int main(void)
{
    pure_slip();
    combined_slip();
    linear();
    return tu_finish();
}
