/* The serial N_Vector operations CVODE calls on every step, compiled with the
 * project's optimisation: the distribution's SUNDIALS library can be built
 * without it (Debian's 6.4.1 is), and with 20-odd states a step's vector
 * operations cost more than its right-hand sides. Each operation does the
 * same floating-point operations in the same order as SUNDIALS' serial
 * vector (including its special cases of N_VLinearSum and N_VScale), so
 * the integration is unchanged to the last bit (docs/scenario.md "Newton
 * matrix"). */
#include "newton.h"

#include <math.h>

#include <nvector/nvector_serial.h>

#define LEN(v)  ((int)NV_LENGTH_S(v))
#define DATA(v) NV_DATA_S(v)

static void linear_sum(double a, N_Vector x, double b, N_Vector y, N_Vector z)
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

static void set_const(double c, N_Vector z)
{
    int n = LEN(z);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = c;
}

static void prod(N_Vector x, N_Vector y, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x), *yd = DATA(y);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = xd[i] * yd[i];
}

static void quotient(N_Vector x, N_Vector y, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x), *yd = DATA(y);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = xd[i] / yd[i];
}

static void scale(double c, N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = c * xd[i];
}

static void absolute(N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = fabs(xd[i]);
}

static void inverse(N_Vector x, N_Vector z)
{
    int n = LEN(z);
    const double *xd = DATA(x);
    double *zd = DATA(z);
    for (int i = 0; i < n; i++)
        zd[i] = 1.0 / xd[i];
}

static void add_const(N_Vector x, double b, N_Vector z)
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

static void compare(double c, N_Vector x, N_Vector z)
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
static int linear_combination(int nvec, double *c, N_Vector *x, N_Vector z)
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
static int scale_add_multi(int nvec, double *a, N_Vector x, N_Vector *y, N_Vector *z)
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

static int scale_array(int nvec, double *c, N_Vector *x, N_Vector *z)
{
    for (int i = 0; i < nvec; i++)
        scale(c[i], x[i], z[i]);
    return 0;
}

void tvsim__nvector_fast_ops(N_Vector v)
{
    if (!v || N_VGetVectorID(v) != SUNDIALS_NVEC_SERIAL) return;
    N_Vector_Ops o = v->ops;
    o->nvlinearsum = linear_sum;
    o->nvconst = set_const;
    o->nvprod = prod;
    o->nvdiv = quotient;
    o->nvscale = scale;
    o->nvabs = absolute;
    o->nvinv = inverse;
    o->nvaddconst = add_const;
    o->nvdotprod = dot;
    o->nvdotprodlocal = dot;
    o->nvmaxnorm = max_norm;
    o->nvmaxnormlocal = max_norm;
    o->nvwrmsnorm = wrms_norm;
    o->nvwsqrsumlocal = wsqr_sum;
    o->nvmin = min_value;
    o->nvminlocal = min_value;
    o->nvcompare = compare;
    o->nvinvtest = inv_test;
    o->nvinvtestlocal = inv_test;
    o->nvlinearcombination = linear_combination;
    o->nvscaleaddmulti = scale_add_multi;
    o->nvscalevectorarray = scale_array;
}
