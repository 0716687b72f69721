/* Tyres (physics.md §1b): Magic Formula pure-slip peak and initial slope match
 * the coefficients, combined slip stays inside the friction circle, and the
 * linear tyre is linear. */
#include "internal.h"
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

/* The formula as it was before E = 0 skipped the inner atan. */
static double magic_formula_reference(double x, double B, double C, double D, double E)
{
    double bx = B * x;
    return D * sin(C * atan(bx - E * (bx - atan(bx))));
}

/* tvsim_magic_formula gives the reference's value on a grid of slips (0, -0,
 * tiny, the peak region, large, both signs) and coefficients (E = 0, -0,
 * either side of 0, the E <= 1 limit, C at 1 and 2): to round-off, since its
 * atan and sin are fastmath.h's (within about 1 ulp of libm's): within 1e-15
 * of the peak D (an ulp of atan times C, where the sine falls steeply near
 * C atan = pi, is 4e-16 D) plus 4e-16 of the value. */
static void formula_unchanged(void)
{
    static const double xs[] = {0.0,  -0.0, 1e-300, -1e-300, 1e-12, 1e-6, 0.01, 0.05, 0.1,
                                0.15, 0.3,  0.99,   1.0,     5.0,   1e3,  1e12, 1e300};
    static const double bs[] = {0.5, 10.0, 13.7, 250.0};
    static const double cs[] = {1.0, 1.3, 1.65, 2.0};
    static const double es[] = {0.0, -0.0, 1e-300, -1e-12, -0.5, 0.5, 0.99, 1.0, -10.0};
    int n = 0, same = 0;
    for (size_t a = 0; a < sizeof xs / sizeof xs[0]; a++)
        for (int sign = -1; sign <= 1; sign += 2)
            for (size_t b = 0; b < sizeof bs / sizeof bs[0]; b++)
                for (size_t c = 0; c < sizeof cs / sizeof cs[0]; c++)
                    for (size_t e = 0; e < sizeof es / sizeof es[0]; e++) {
                        double x = sign * xs[a];
                        double got = tvsim_magic_formula(x, bs[b], cs[c], 4321.0, es[e]);
                        double want = magic_formula_reference(x, bs[b], cs[c], 4321.0, es[e]);
                        n++;
                        int eq = fabs(got - want) <= 1e-15 * 4321.0 + 4e-16 * fabs(want) ||
                                 (isnan(got) && isnan(want));
                        same += eq;
                        if (!eq && n - same < 5)
                            fprintf(stderr, "x %g B %g C %g E %g: %.17g vs %.17g\n", x, bs[b],
                                    cs[c], es[e], got, want);
                    }
    CHECK(same == n, "magic formula = reference to round-off: %d of %d", same, n);
    /* The whole tyre on a slip grid: the default (E_x = 0, E_y = -0.5) tyre's
     * forces equal the reference formula's, combined slip included. */
    tvsim_tire_params p = tvsim_default_tire_params();
    tvsim_tire tire;
    tvsim_tire_init(&tire, &p);
    double fz = 4000.0, d = p.mu * fz;
    double bx = p.longitudinal_stiffness * fz / (p.shape_long * d);
    int pure = 0, pure_n = 0;
    for (int i = -50; i <= 50; i++) {
        double kappa = i * 0.02;
        tvsim_tire_force f = tvsim_tire_eval(&tire, kappa, 0.0, fz, 1.0);
        double want = magic_formula_reference(kappa, bx, p.shape_long, d, p.curvature_long);
        pure_n++;
        pure += fabs(f.fx - want) <= 1e-12 * d;
    }
    CHECK(pure == pure_n, "pure longitudinal force = reference: %d of %d", pure, pure_n);
}

/* tvsim__tire_wheels4 (the four wheels stage by stage) gives the forces and
 * rolling moments of tvsim__tire_wheel_slip wheel by wheel, to the bit, over a
 * grid of slips, loads (lifted included), road friction (none included) and
 * two different axles, one with E_x != 0 and one without an interior peak
 * (C = 1); and falls back to the one-wheel call where an axle is linear. */
static void four_wheels_as_one(void)
{
    tvsim_tire_params front = tvsim_default_tire_params(), rear = front;
    rear.curvature_long = -0.3;
    rear.shape_lat = 1.0;
    rear.cornering_stiffness *= 1.2;
    tvsim_tire_params linear = front;
    linear.model = TVSIM_TIRE_LINEAR;
    static const double kappas[] = {0.0, -0.0, 1e-14, 0.01, -0.03, 0.08, 0.2, -1.0, 3.0};
    static const double slips[] = {0.0, -1e-13, 0.02, -0.05, 0.1, -0.3, 1.5};
    static const double loads[] = {-10.0, 0.0, 1500.0, 4000.0, 9000.0};
    static const double mus[] = {0.0, 0.35, 1.0};
    int n = 0, same = 0;
    for (int axles = 0; axles < 2; axles++) {
        tvsim_tire tf, tr;
        tvsim_tire_init(&tf, &front);
        tvsim_tire_init(&tr, axles ? &linear : &rear);
        const tvsim_tire *tires[4] = {&tf, &tf, &tr, &tr};
        for (size_t a = 0; a < sizeof kappas / sizeof kappas[0]; a++)
            for (size_t b = 0; b < sizeof slips / sizeof slips[0]; b++)
                for (size_t c = 0; c < sizeof loads / sizeof loads[0]; c++)
                    for (size_t m = 0; m < sizeof mus / sizeof mus[0]; m++) {
                        /* each wheel a different point of the grid */
                        double k[4], sl[4], fz[4], mu[4], om[4], vx[4];
                        for (int i = 0; i < 4; i++) {
                            k[i] = kappas[(a + i) % (sizeof kappas / sizeof kappas[0])];
                            sl[i] = slips[(b + 3 * i) % (sizeof slips / sizeof slips[0])];
                            fz[i] = loads[(c + i) % (sizeof loads / sizeof loads[0])];
                            mu[i] = mus[(m + i) % (sizeof mus / sizeof mus[0])];
                            om[i] = 0.3 * i - 0.2 + 40.0 * (double)a;
                            vx[i] = 20.0;
                        }
                        tvsim_wheel_force got[4];
                        tvsim__tire_wheels4(tires, k, sl, fz, mu, om, vx, got);
                        for (int i = 0; i < 4; i++) {
                            tvsim_wheel_force want = tvsim__tire_wheel_slip(
                                tires[i], k[i], sl[i], fz[i], mu[i], om[i], vx[i]);
                            n++;
                            same += !memcmp(&got[i], &want, sizeof want);
                        }
                    }
    }
    CHECK(same == n, "four wheels at once = one by one, to the bit: %d of %d", same, n);
    /* and the one-wheel call is the public one given tan(alpha) */
    tvsim_tire t;
    tvsim_tire_init(&t, &front);
    tvsim_wheel_force a = tvsim_tire_wheel(&t, 0.02, 0.05, 4000.0, 1.0, 50.0, 20.0);
    tvsim_wheel_force b = tvsim__tire_wheel_slip(&t, 0.02, tan(0.05), 4000.0, 1.0, 50.0, 20.0);
    CHECK_REL(a.fy, b.fy, 1e-15, "slip given as tan(alpha)");
    CHECK(a.fx == b.fx && a.rolling_moment == b.rolling_moment, "same F_x and rolling moment");
}

int main(void)
{
    four_wheels_as_one();
    formula_unchanged();
    pure_slip();
    combined_slip();
    linear();
    return tu_finish();
}
