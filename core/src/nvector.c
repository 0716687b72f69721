/* The serial N_Vector operations CVODE calls on every step, compiled with the
 * project's optimisation: the distribution's SUNDIALS library can be built
 * without it (Debian's 6.4.1 is), and with 20-odd states a step's vector
 * operations cost more than its right-hand sides. Each operation does the
 * same floating-point operations in the same order as SUNDIALS' serial
 * vector (including its special cases of N_VLinearSum and N_VScale), so
 * the integration is unchanged to the last bit (docs/scenario.md "Newton
 * matrix"). */
#include "newton.h"
#include "session.h"

#include <math.h>

#include <nvector/nvector_serial.h>

#define LEN(v)  ((int)NV_LENGTH_S(v))
#define DATA(v) NV_DATA_S(v)

/* The element-by-element operations are compiled once per instruction set
 * (below); the reductions (dot, norms, min) stay as they are: a wider sum
 * would add in another order. */
#define ELEMENTWISE static inline __attribute__((always_inline))

ELEMENTWISE void linear_sum_body(double a, N_Vector x, double b, N_Vector y, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x), *yd = DATA(y);
    double *zd = DATA(z);
    /* SUNDIALS' cases where a*x + b*y would round differently: a (x + y)
     * when a == b and a (x - y) when a == -b, ±1 aside (exact either way). */
    if (a == b && a != 1.0 && a != -1.0) {
        for (int i = 0; i < n; i++)
            zd[i] = a * (xd[i] + yd[i]);
    } else if (a == -b && a != 1.0 && a != -1.0) {
        for (int i = 0; i < n; i++)
            zd[i] = a * (xd[i] - yd[i]);
    } else if (b == 1.0) {
        for (int i = 0; i < n; i++)
            zd[i] = a * xd[i] + yd[i];
    } else if (a == 1.0) {
        for (int i = 0; i < n; i++)
            zd[i] = xd[i] + b * yd[i];
    } else {
        for (int i = 0; i < n; i++)
            zd[i] = a * xd[i] + b * yd[i];
    }
}

ELEMENTWISE void set_const_body(double c, N_Vector z)
{
    int n = LEN(z);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = c;
}

ELEMENTWISE void prod_body(N_Vector x, N_Vector y, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x), *yd = DATA(y);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = xd[i] * yd[i];
}

ELEMENTWISE void quotient_body(N_Vector x, N_Vector y, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x), *yd = DATA(y);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = xd[i] / yd[i];
}

ELEMENTWISE void scale_body(double c, N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = c * xd[i];
}

ELEMENTWISE void absolute_body(N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = fabs(xd[i]);
}

ELEMENTWISE void inverse_body(N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = 1.0 / xd[i];
}

ELEMENTWISE void add_const_body(N_Vector x, double b, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = xd[i] + b;
}

static double dot(N_Vector x, N_Vector y)
{
    int n = LEN(x);
    const double *xd = DATA(x), *yd = DATA(y);
    double sum = 0.0;
    for (int i = 0; i < n; i++)
        sum += xd[i] * yd[i];
    return sum;
}

static double max_norm(N_Vector x)
{
    int n = LEN(x);
    const double *xd = DATA(x);
    double m = 0.0;
    for (int i = 0; i < n; i++)
        if (fabs(xd[i]) > m) m = fabs(xd[i]);
    return m;
}

static double wsqr_sum(N_Vector x, N_Vector w)
{
    int n = LEN(x);
    const double *xd = DATA(x), *wd = DATA(w);
    double sum = 0.0;
    for (int i = 0; i < n; i++) {
        double p = xd[i] * wd[i];
        sum += p * p;
    }
    return sum;
}

static double wrms_norm(N_Vector x, N_Vector w)
{
    double m = wsqr_sum(x, w) / LEN(x);
    return m <= 0.0 ? 0.0 : sqrt(m); /* SUNRsqrt */
}

static double min_value(N_Vector x)
{
    int n = LEN(x);
    const double *xd = DATA(x);
    double m = xd[0];
    for (int i = 1; i < n; i++)
        if (xd[i] < m) m = xd[i];
    return m;
}

ELEMENTWISE void compare_body(double c, N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = fabs(xd[i]) >= c ? 1.0 : 0.0;
}

static sunbooleantype inv_test(N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    sunbooleantype ok = SUNTRUE;
    for (int i = 0; i < n; i++) {
        if (xd[i] == 0.0)
            ok = SUNFALSE;
        else
            zd[i] = 1.0 / xd[i];
    }
    return ok;
}

/* z = sum c_i X_i, as SUNDIALS' fallback: c_0 X_0, then z += c_i X_i. */
ELEMENTWISE int linear_combination_body(int nvec, double *c, N_Vector *x, N_Vector z)
{
    int n = LEN(z);
    double *zd = DATA(z);
    const double *x0 = DATA(x[0]);
    for (int j = 0; j < n; j++)
        zd[j] = c[0] * x0[j];
    for (int i = 1; i < nvec; i++) {
        const double *xd = DATA(x[i]);
        double ci = c[i];
        for (int j = 0; j < n; j++)
            zd[j] = ci * xd[j] + zd[j];
    }
    return 0;
}

/* Z_i = a_i x + Y_i. */
ELEMENTWISE int scale_add_multi_body(int nvec, double *a, N_Vector x, N_Vector *y, N_Vector *z)
{
    int n = LEN(x);
    const double *xd = DATA(x);
    for (int i = 0; i < nvec; i++) {
        const double *yd = DATA(y[i]);
        double *zd = DATA(z[i]);
        for (int j = 0; j < n; j++)
            zd[j] = a[i] * xd[j] + yd[j];
    }
    return 0;
}

ELEMENTWISE int scale_array_body(int nvec, double *c, N_Vector *x, N_Vector *z)
{
    for (int i = 0; i < nvec; i++)
        scale_body(c[i], x[i], z[i]);
    return 0;
}

/* Each element-by-element operation for the baseline x86-64, AVX2 and
 * AVX-512: element i of the result is the same expression of element i of
 * the operands in every clone, and without FMA (the build is ISO C17, so
 * -ffp-contract=off) each rounds alike, so every clone gives the same bits
 * (tests/unit/test_nvector.c checks each against SUNDIALS'). */
#define CLONES(SUFFIX, ATTR)                                                                       \
    ATTR static void linear_sum##SUFFIX(double a, N_Vector x, double b, N_Vector y, N_Vector z)    \
    {                                                                                              \
        linear_sum_body(a, x, b, y, z);                                                            \
    }                                                                                              \
    ATTR static void set_const##SUFFIX(double c, N_Vector z)                                       \
    {                                                                                              \
        set_const_body(c, z);                                                                      \
    }                                                                                              \
    ATTR static void prod##SUFFIX(N_Vector x, N_Vector y, N_Vector z)                              \
    {                                                                                              \
        prod_body(x, y, z);                                                                        \
    }                                                                                              \
    ATTR static void quotient##SUFFIX(N_Vector x, N_Vector y, N_Vector z)                          \
    {                                                                                              \
        quotient_body(x, y, z);                                                                    \
    }                                                                                              \
    ATTR static void scale##SUFFIX(double c, N_Vector x, N_Vector z)                               \
    {                                                                                              \
        scale_body(c, x, z);                                                                       \
    }                                                                                              \
    ATTR static void absolute##SUFFIX(N_Vector x, N_Vector z)                                      \
    {                                                                                              \
        absolute_body(x, z);                                                                       \
    }                                                                                              \
    ATTR static void inverse##SUFFIX(N_Vector x, N_Vector z)                                       \
    {                                                                                              \
        inverse_body(x, z);                                                                        \
    }                                                                                              \
    ATTR static void add_const##SUFFIX(N_Vector x, double b, N_Vector z)                           \
    {                                                                                              \
        add_const_body(x, b, z);                                                                   \
    }                                                                                              \
    ATTR static void compare##SUFFIX(double c, N_Vector x, N_Vector z)                             \
    {                                                                                              \
        compare_body(c, x, z);                                                                     \
    }                                                                                              \
    ATTR static int linear_combination##SUFFIX(int nvec, double *c, N_Vector *x, N_Vector z)       \
    {                                                                                              \
        return linear_combination_body(nvec, c, x, z);                                             \
    }                                                                                              \
    ATTR static int scale_add_multi##SUFFIX(int nvec, double *a, N_Vector x, N_Vector *y,          \
                                            N_Vector *z)                                           \
    {                                                                                              \
        return scale_add_multi_body(nvec, a, x, y, z);                                             \
    }                                                                                              \
    ATTR static int scale_array##SUFFIX(int nvec, double *c, N_Vector *x, N_Vector *z)             \
    {                                                                                              \
        return scale_array_body(nvec, c, x, z);                                                    \
    }                                                                                              \
    static void set_elementwise##SUFFIX(N_Vector_Ops o)                                            \
    {                                                                                              \
        o->nvlinearsum = linear_sum##SUFFIX;                                                       \
        o->nvconst = set_const##SUFFIX;                                                            \
        o->nvprod = prod##SUFFIX;                                                                  \
        o->nvdiv = quotient##SUFFIX;                                                               \
        o->nvscale = scale##SUFFIX;                                                                \
        o->nvabs = absolute##SUFFIX;                                                               \
        o->nvinv = inverse##SUFFIX;                                                                \
        o->nvaddconst = add_const##SUFFIX;                                                         \
        o->nvcompare = compare##SUFFIX;                                                            \
        o->nvlinearcombination = linear_combination##SUFFIX;                                       \
        o->nvscaleaddmulti = scale_add_multi##SUFFIX;                                              \
        o->nvscalevectorarray = scale_array##SUFFIX;                                               \
    }

CLONES(_baseline, )
/* Chosen by a plain branch, not an ifunc (ThreadSanitizer, see session.c). */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define TVSIM__NV_WIDE 1
CLONES(_avx2, __attribute__((target("avx2"))))
CLONES(_avx512f, __attribute__((target("avx512f,prefer-vector-width=512"))))
#else
#define TVSIM__NV_WIDE 0
#endif

int tvsim__nvector_fast_ops_isa(N_Vector v, int isa)
{
    if (!v || N_VGetVectorID(v) != SUNDIALS_NVEC_SERIAL) return -1;
    if (isa < 0) /* the widest this CPU has */
        isa = tvsim__output_isa_supported(TVSIM__ISA_AVX512F) ? TVSIM__ISA_AVX512F
              : tvsim__output_isa_supported(TVSIM__ISA_AVX2)  ? TVSIM__ISA_AVX2
                                                              : TVSIM__ISA_BASELINE;
    if (!tvsim__output_isa_supported(isa)) return -1;
    N_Vector_Ops o = v->ops;
#if TVSIM__NV_WIDE
    if (isa == TVSIM__ISA_AVX512F)
        set_elementwise_avx512f(o);
    else if (isa == TVSIM__ISA_AVX2)
        set_elementwise_avx2(o);
    else
#endif
        set_elementwise_baseline(o);
    o->nvdotprod = dot;
    o->nvdotprodlocal = dot;
    o->nvmaxnorm = max_norm;
    o->nvmaxnormlocal = max_norm;
    o->nvwrmsnorm = wrms_norm;
    o->nvwsqrsumlocal = wsqr_sum;
    o->nvmin = min_value;
    o->nvminlocal = min_value;
    o->nvinvtest = inv_test;
    o->nvinvtestlocal = inv_test;
    return isa;
}

void tvsim__nvector_fast_ops(N_Vector v)
{
    tvsim__nvector_fast_ops_isa(v, -1);
}
