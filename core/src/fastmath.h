/* Inline atan, sin, cos and tan for the tyre and body right-hand side
 * (docs/tyres.md "Fast elementary functions"). glibc's correctly rounded
 * versions save and restore the rounding mode on every call; these do not,
 * and inline they overlap across the four wheels. Measured error against a
 * long-double reference (tests/unit/test_fastmath.c): under 1 ulp for atan,
 * sin and cos, under 2 ulp for tan. Round-to-nearest is assumed (the default:
 * nothing in TVSim changes it). Arguments outside the reduction's range
 * (|x| > 2^19 pi/2), inf and NaN go to libm. */
#ifndef TVSIM_FASTMATH_H
#define TVSIM_FASTMATH_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* atan(k/8) and pi/2 - atan(k/8), k = 0..8, each as a double and the double
 * nearest its remainder (computed with 300-bit arithmetic). */
static const double tvsim__atan_hi[9] = {0.0,
                                         0.12435499454676144,
                                         0.24497866312686414,
                                         0.35877067027057225,
                                         0.4636476090008061,
                                         0.5585993153435624,
                                         0.6435011087932844,
                                         0.7188299996216245,
                                         0.7853981633974483};
static const double tvsim__atan_lo[9] = {0.0,
                                         -3.1253241424539383e-18,
                                         1.0698755618734451e-17,
                                         -2.4623815582638635e-17,
                                         2.2698777452961687e-17,
                                         -5.4556305485916264e-18,
                                         1.5834785051444286e-17,
                                         -2.1478388444456983e-17,
                                         3.061616997868383e-17};
static const double tvsim__acot_hi[9] = {
    1.5707963267948966, 1.446441332248135,  1.3258176636680326,
    1.2120256565243244, 1.1071487177940904, 1.0121970114513341,
    0.9272952180016122, 0.8519663271732721, 0.7853981633974483};
static const double tvsim__acot_lo[9] = {
    6.123233995736766e-17,  9.211323971545052e-17,  -8.824429373951136e-17,
    3.034500430874847e-17,  9.40447137356638e-17,   6.668797050595929e-17,
    4.5397554905923374e-17, -2.831157406069101e-17, 3.061616997868383e-17};

/* atan(t) - t for |t| <= 7/64: t^3 q(t^2), q the Chebyshev fit of degree 5 on
 * [0, (7/64)^2] (relative error of atan under 2e-18 before rounding). */
static inline double tvsim__atan_tail(double t)
{
    /* Estrin's scheme: a shorter dependency chain than Horner's */
    double z = t * t, z2 = z * z, z4 = z2 * z2;
    double q = (-0.33333333333333326 + z * 0.1999999999994435) +
               z2 * (-0.14285714231401692 + z * 0.11111091709665041) +
               z4 * (-0.09087771939437787 + z * 0.07457709664468566);
    return t * z * q;
}

/* atan(x): |x| <= 1 as atan(c) + atan((x - c) / (1 + x c)), c = k/8 nearest x
 * but 0 below 7/64 (so |t| stays well under the result and its rounding
 * costs under 1/4 ulp); |x| > 1 as pi/2 - atan(c) - atan((1 - c x) / (x + c)),
 * c = k/8 nearest 1/x. The reduced |t| <= 7/64; x - c is exact (Sterbenz) and
 * so is 1 - c x_hi. */
static inline double tvsim__atan(double x)
{
    double ax = fabs(x), res;
    if (ax < 0.109375) {
        res = ax + tvsim__atan_tail(ax); /* c = 0: no division */
    } else if (ax <= 1.0) {
        /* c = k/8 by the 1.5 2^52 rounding trick: shorter than via an integer */
        double c = ((ax * 8.0 + 6755399441055744.0) - 6755399441055744.0) * 0.125;
        int k = (int)(c * 8.0);
        double t = (ax - c) / (1.0 + ax * c);
        res = tvsim__atan_hi[k] + (tvsim__atan_lo[k] + (t + tvsim__atan_tail(t)));
    } else {
        if (!(ax <= DBL_MAX)) return x != x ? x + x : copysign(tvsim__acot_hi[0], x);
        int k = (int)(8.0 / ax + 0.5);
        double c = 0.125 * k;
        /* c has 4 significant bits: c times the top 49 bits of x is exact. */
        uint64_t bits;
        memcpy(&bits, &ax, sizeof bits);
        bits &= ~(uint64_t)0xF;
        double xh;
        memcpy(&xh, &bits, sizeof xh);
        double num = (1.0 - c * xh) - c * (ax - xh);
        double t = num / (ax + c);
        res = tvsim__acot_hi[k] - ((t + tvsim__atan_tail(t)) - tvsim__acot_lo[k]);
    }
    return signbit(x) ? -res : res;
}

/* pi/2 in four parts, the first three of 33 bits, so n times each is exact
 * for n < 2^20 (152 bits of pi/2 in all); 2/pi to pick n. */
#define TVSIM__PIO2_1    1.5707963267341256
#define TVSIM__PIO2_2    6.077100506303966e-11
#define TVSIM__PIO2_3    2.0222662487111665e-21
#define TVSIM__PIO2_4    8.4784276603689e-32
#define TVSIM__2_OVER_PI 0.6366197723675814
#define TVSIM__TRIG_MAX  823549.6645826427 /* 2^19 pi/2 */

/* sin r = r + r^3 S(r^2) and cos r = 1 - r^2/2 + r^4 K(r^2) for |r| <= pi/4
 * (about): S and K Chebyshev fits of degree 5 on [0, (pi/4)^2] (relative error
 * under 2e-17 before rounding), in Estrin's scheme. */
static inline double tvsim__sin_poly(double z)
{
    double z2 = z * z, z4 = z2 * z2;
    return (-0.16666666666666666 + z * 0.008333333333330948) +
           z2 * (-0.00019841269836758574 + z * 2.755731610255244e-06) +
           z4 * (-2.5051131845003624e-08 + z * 1.5918129294866608e-10);
}

static inline double tvsim__cos_poly(double z)
{
    double z2 = z * z, z4 = z2 * z2;
    return (0.041666666666666664 + z * -0.0013888888888887398) +
           z2 * (2.480158729876569e-05 + z * -2.7557317271729793e-07) +
           z4 * (2.08761462684032e-09 + z * -1.1382632425521717e-11);
}

/* sin and cos of r = hi + lo, |lo| <= ulp(hi) / 2. */
static inline double tvsim__sin_kernel(double hi, double lo)
{
    double z = hi * hi;
    return hi + (hi * z * tvsim__sin_poly(z) + lo * (1.0 - 0.5 * z));
}

static inline double tvsim__cos_kernel(double hi, double lo)
{
    double z = hi * hi, hz = 0.5 * z;
    double w = 1.0 - hz;
    double e = (1.0 - w) - hz; /* the rounding error of w, exactly */
    return w + (e + (z * z * tvsim__cos_poly(z) - hi * lo));
}

/* a - b = s + err exactly (Knuth's two-sum). */
static inline double tvsim__two_diff(double a, double b, double *err)
{
    double s = a - b, bb = a - s;
    *err = (a - (s + bb)) + (bb - b);
    return s;
}

/* |x| = n pi/2 + hi + lo, |hi + lo| <= pi/4 (about), |lo| <= ulp(hi) (about);
 * n >= 0. x - n P1 is exact, n (P2 + P3) is carried as a sum and an error, and
 * the one rounded subtraction is tracked exactly, so hi + lo keeps its
 * precision even where x is close to a multiple of pi/2. */
static inline int tvsim__reduce(double ax, double *hi, double *lo)
{
    if (ax <= 0.7853981633974483) {
        *hi = ax;
        *lo = 0.0;
        return 0;
    }
    const double shift = 6755399441055744.0; /* 1.5 2^52: adding it rounds to an integer */
    double fn = (ax * TVSIM__2_OVER_PI + shift) - shift;
    double y = ax - fn * TVSIM__PIO2_1;                      /* exact: n P1 exact, then Sterbenz */
    double p2 = fn * TVSIM__PIO2_2, p3 = fn * TVSIM__PIO2_3; /* exact */
    double q = p2 + p3, eq = (p2 - q) + p3;                  /* q + eq = p2 + p3 exactly */
    double e;
    double h = tvsim__two_diff(y, q, &e);
    *lo = (e - eq) - fn * TVSIM__PIO2_4;
    *hi = h;
    return (int)fn;
}

static inline void tvsim__sincos(double x, double *s, double *c)
{
    double ax = fabs(x);
    if (!(ax <= TVSIM__TRIG_MAX)) {
        *s = sin(x);
        *c = cos(x);
        return;
    }
    if (ax < 0x1p-27) { /* x - x^3/6 rounds to x; 1 - x^2/2 to 1 */
        *s = x;
        *c = 1.0;
        return;
    }
    double hi, lo;
    int n = tvsim__reduce(ax, &hi, &lo);
    double sk = tvsim__sin_kernel(hi, lo), ck = tvsim__cos_kernel(hi, lo);
    double sv, cv;
    switch (n & 3) {
    case 0:
        sv = sk, cv = ck;
        break;
    case 1:
        sv = ck, cv = -sk;
        break;
    case 2:
        sv = -sk, cv = -ck;
        break;
    default:
        sv = -ck, cv = sk;
        break;
    }
    *s = signbit(x) ? -sv : sv;
    *c = cv;
}

static inline double tvsim__sin(double x)
{
    double ax = fabs(x);
    if (!(ax <= TVSIM__TRIG_MAX)) return sin(x);
    if (ax < 0x1p-27) return x;
    double hi, lo;
    int n = tvsim__reduce(ax, &hi, &lo);
    double v = n & 1 ? tvsim__cos_kernel(hi, lo) : tvsim__sin_kernel(hi, lo);
    if (n & 2) v = -v;
    return signbit(x) ? -v : v;
}

static inline double tvsim__cos(double x)
{
    double ax = fabs(x);
    if (!(ax <= TVSIM__TRIG_MAX)) return cos(x);
    if (ax < 0x1p-27) return 1.0;
    double hi, lo;
    int n = tvsim__reduce(ax, &hi, &lo);
    double v = n & 1 ? tvsim__sin_kernel(hi, lo) : tvsim__cos_kernel(hi, lo);
    if ((n + 1) & 2) v = -v;
    return v;
}

/* hi + lo = a b exactly (Dekker's product, no FMA needed). */
static inline double tvsim__two_prod(double a, double b, double *lo)
{
    const double split = 134217729.0; /* 2^27 + 1 */
    double ca = split * a, ah = ca - (ca - a), al = a - ah;
    double cb = split * b, bh = cb - (cb - b), bl = b - bh;
    double p = a * b;
    *lo = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
    return p;
}

/* tan: a polynomial (Chebyshev fit of degree 7 in x^2, relative error 1.2e-19)
 * up to 1/4; beyond, sin / cos of the reduced argument (-cos / sin in odd quadrants), the
 * quotient corrected once from its exact remainder: a plain division of the
 * two rounded kernels would add their errors (over 2 ulp). */
static inline double tvsim__tan(double x)
{
    double ax = fabs(x);
    if (!(ax <= TVSIM__TRIG_MAX)) return tan(x);
    if (ax < 0x1p-27) return x;
    if (ax <= 0.25) { /* small angles (tyre slips): tan x = x + x^3 T(x^2), no division */
        double z = x * x, z2 = z * z, z4 = z2 * z2;
        double t = (0.3333333333333333 + z * 0.1333333333333372) +
                   z2 * (0.05396825396696038 + z * 0.021869488701409756) +
                   z4 * ((0.008863225176494195 + z * 0.0035924795229057356) +
                         z2 * (0.0014492512080433652 + z * 0.00065358097705161));
        return x + x * z * t;
    }
    double hi, lo;
    int n = tvsim__reduce(ax, &hi, &lo);
    /* sin r = s + sl, cos r = c + cl with the kernels' last additions kept apart */
    double z = hi * hi, hz = 0.5 * z;
    double sp = tvsim__sin_poly(z), cp = tvsim__cos_poly(z);
    double s0 = hi, s0l = hi * z * sp + lo * (1.0 - hz);
    double c0 = 1.0 - hz, c0l = (((1.0 - c0) - hz) + (z * z * cp - hi * lo));
    /* renormalised (fast two-sum): the low parts are then below half an ulp */
    double s = s0 + s0l, sl = s0l - (s - s0);
    double c = c0 + c0l, cl = c0l - (c - c0);
    double num = s, numl = sl, den = c, denl = cl;
    if (n & 1) {
        num = -c, numl = -cl, den = s, denl = sl;
    }
    double q = num / den, pl;
    double p = tvsim__two_prod(q, den, &pl);
    double v = q + ((((num - p) - pl) + numl) - q * denl) / den;
    return signbit(x) ? -v : v;
}

#endif
