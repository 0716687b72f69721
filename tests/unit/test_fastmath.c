/* The inline atan, sin, cos and tan of core/src/fastmath.h against a
 * long-double reference: the largest error in units in the last place over
 * edge cases (zeros, tiny, huge, inf, NaN, the reduction boundaries) and over
 * a million random arguments per function across magnitudes. */
#include <float.h>
#include <stdint.h>

#include "fastmath.h"
#include "testutil.h"

#define PI   3.141592653589793
#define PI_2 1.5707963267948966

/* Bounds measured by this test (docs/tyres.md "Fast elementary functions"). */
#define ATAN_MAX_ULP 1.25
#define SIN_MAX_ULP  1.0
#define COS_MAX_ULP  1.0
#define TAN_MAX_ULP  1.25

typedef struct fn_case {
    const char *name;
    double (*fast)(double);
    long double (*ref)(long double);
    double bound;
    double worst_ulp, worst_x;
    long n;
} fn_case;

static double fast_sin_only(double x)
{
    return tvsim__sin(x);
}
static double fast_cos_only(double x)
{
    return tvsim__cos(x);
}
static double fast_tan(double x)
{
    return tvsim__tan(x);
}
static double fast_atan(double x)
{
    return tvsim__atan(x);
}

/* The error of got in ulps of the exact value ref (a double's ulp at ref's
 * binade, 2^-1074 at least). Special values must match exactly (both NaN, or
 * equal with the same sign of zero): else a huge error. */
static double ulp_error(double got, long double ref)
{
    if (isnan(ref) || isinf(ref) || ref == 0.0L) {
        if (isnan(ref)) return isnan(got) ? 0.0 : INFINITY;
        if (got != (double)ref || !signbit(got) != !signbit(ref)) return INFINITY;
        return 0.0;
    }
    if (!isfinite(got)) return INFINITY;
    int e = ilogbl(ref);
    if (e < DBL_MIN_EXP - 1) e = DBL_MIN_EXP - 1;
    long double ulp = ldexpl(1.0L, e - (DBL_MANT_DIG - 1));
    return (double)(fabsl((long double)got - ref) / ulp);
}

static void check_one(fn_case *c, double x)
{
    double got = c->fast(x);
    double err = ulp_error(got, c->ref((long double)x));
    /* the reference rounded to double must itself be within half an ulp */
    c->n++;
    if (err > c->worst_ulp || (isnan(err) && !isnan(c->worst_ulp))) {
        c->worst_ulp = err;
        c->worst_x = x;
    }
}

/* x and its neighbours up to 3 ulp either side, and -x likewise. */
static void check_around(fn_case *c, double x)
{
    for (int sgn = 0; sgn < 2; sgn++) {
        double v = sgn ? -x : x, up = v, down = v;
        check_one(c, v);
        for (int i = 0; i < 3; i++) {
            up = nextafter(up, INFINITY);
            down = nextafter(down, -INFINITY);
            check_one(c, up);
            check_one(c, down);
        }
    }
}

/* splitmix64: a fixed, reproducible stream. */
static uint64_t next_random(uint64_t *state)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform01(uint64_t *state)
{
    return (double)(next_random(state) >> 11) * 0x1p-53;
}

static void check_edges(fn_case *c)
{
    static const double specials[] = {
        0.0,  0x1p-1074, 0x1p-1022, 1e-300, 1e-30,   0x1p-28,  0x1p-27, 0x1p-26,
        1e-8, 1e-4,      0.1,       0.5,    1.0,     2.0,      10.0,    1e3,
        1e8,  0x1p52,    0x1p66,    1e300,  DBL_MAX, INFINITY, NAN,     TVSIM__TRIG_MAX};
    for (size_t i = 0; i < sizeof specials / sizeof specials[0]; i++)
        check_around(c, specials[i]);
    /* atan's reduction boundaries: c = k/8 switches at (2k+1)/16 below 1 and
     * at 16/(2k+1) above. */
    for (int k = 0; k < 8; k++) {
        check_around(c, (2.0 * k + 1.0) / 16.0);
        check_around(c, 16.0 / (2.0 * k + 1.0));
    }
    /* The trig reductions: odd multiples of pi/4 (quadrant switches) and the
     * doubles nearest multiples of pi/2 (results near 0), up to the fast range's end. */
    for (int n = 1; n <= 2000; n++) {
        check_around(c, n * (PI / 4));
        check_around(c, n * PI_2);
    }
    for (int e = 11; e <= 19; e++) {
        double n = ldexp(1.0, e);
        check_around(c, n * PI_2);
        check_around(c, (n - 1) * PI_2);
        check_around(c, (n + 0.5) * PI_2);
    }
}

static void check_random(fn_case *c, uint64_t seed)
{
    uint64_t state = seed;
    /* Half uniform on [-pi, pi] (the tyre's and the body's range), half
     * log-uniform magnitudes from 2^-40 to 2^40, random sign. */
    for (long i = 0; i < 500000; i++)
        check_one(c, (2.0 * uniform01(&state) - 1.0) * PI);
    for (long i = 0; i < 500000; i++) {
        double x = ldexp(1.0 + uniform01(&state), (int)(next_random(&state) % 81) - 40);
        check_one(c, next_random(&state) & 1 ? -x : x);
    }
}

int main(void)
{
    fn_case cases[] = {
        {"atan", fast_atan, atanl, ATAN_MAX_ULP, 0, 0, 0},
        {"sin", fast_sin_only, sinl, SIN_MAX_ULP, 0, 0, 0},
        {"cos", fast_cos_only, cosl, COS_MAX_ULP, 0, 0, 0},
        {"tan", fast_tan, tanl, TAN_MAX_ULP, 0, 0, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        fn_case *c = &cases[i];
        check_edges(c);
        check_random(c, 0x5EED0000u + i);
        printf("%-4s max error %.3f ulp at x = %.17g (%ld arguments)\n", c->name, c->worst_ulp,
               c->worst_x, c->n);
        CHECK(c->worst_ulp <= c->bound, "%s: %.3f ulp at x = %.17g, bound %.1f", c->name,
              c->worst_ulp, c->worst_x, c->bound);
    }
    /* Exact special values and signs of zero. */
    CHECK(signbit(tvsim__atan(-0.0)) && tvsim__atan(-0.0) == 0.0, "atan(-0) is -0");
    CHECK(signbit(tvsim__sin(-0.0)) && tvsim__sin(-0.0) == 0.0, "sin(-0) is -0");
    CHECK(signbit(tvsim__tan(-0.0)) && tvsim__tan(-0.0) == 0.0, "tan(-0) is -0");
    CHECK(tvsim__cos(-0.0) == 1.0, "cos(-0) is 1");
    CHECK(tvsim__atan(INFINITY) == PI_2 && tvsim__atan(-INFINITY) == -PI_2,
          "atan(+-inf) is +-pi/2");
    CHECK(isnan(tvsim__atan(NAN)) && isnan(tvsim__sin(NAN)) && isnan(tvsim__cos(NAN)) &&
              isnan(tvsim__tan(NAN)),
          "NaN in, NaN out");
    CHECK(isnan(tvsim__sin(INFINITY)) && isnan(tvsim__cos(-INFINITY)) &&
              isnan(tvsim__tan(INFINITY)),
          "trig of inf is NaN");
    /* sincos is sin and cos, bit for bit. */
    uint64_t state = 42;
    long differ = 0;
    for (long i = 0; i < 100000; i++) {
        double x = ldexp(2.0 * uniform01(&state) - 1.0, (int)(next_random(&state) % 40) - 20);
        double s, c;
        tvsim__sincos(x, &s, &c);
        if (memcmp(&s, &(double){tvsim__sin(x)}, sizeof s) ||
            memcmp(&c, &(double){tvsim__cos(x)}, sizeof c))
            differ++;
    }
    CHECK(differ == 0, "sincos differs from sin, cos at %ld of 100000 arguments", differ);
    return tu_finish();
}
