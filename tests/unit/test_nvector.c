/* The optimised serial vector operations (core/src/nvector.c) give the very
 * bits of SUNDIALS' own serial operations (and of its fallbacks for the fused
 * ones CVODE calls), so the integration is unchanged: every operation on
 * random vectors with zeros, signs and magnitudes mixed, every pair of the
 * coefficients SUNDIALS treats specially (±1, 0, a == ±b) and the aliasings
 * CVODE uses (z == x, z == y); and a clone keeps the optimised operations.
 * For each instruction set the CPU has (the element-by-element operations
 * are compiled for each), at lengths around their vector widths. */
#include <nvector/nvector_serial.h>

#include "newton.h"
#include "session.h"
#include "testutil.h"

#define N_MAX 64
#define NVEC  5

/* The vectors' length and the instruction set of the optimised operations:
 * every set the CPU has, at lengths around its vector widths. */
static int N = 23, isa = TVSIM__ISA_BASELINE;

static unsigned long long rng_state = 0x2545f4914f6cdd1dull;

static double uniform(void) /* [0, 1), xorshift64* */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 0x2545f4914f6cdd1dull) >> 11) / 9007199254740992.0;
}

static double random_value(void)
{
    double u = uniform();
    if (u < 0.1) return 0.0;
    double mag = pow(10.0, 12.0 * uniform() - 6.0);
    return u < 0.55 ? mag : -mag;
}

static SUNContext ctx;

/* A pair: the library's vector and the optimised one, same contents. */
typedef struct {
    N_Vector lib, fast;
} pair;

static pair new_pair(void)
{
    pair p = {N_VNew_Serial(N, ctx), N_VNew_Serial(N, ctx)};
    if (tvsim__nvector_fast_ops_isa(p.fast, isa) != isa) CHECK(0, "instruction set %d", isa);
    for (int i = 0; i < N; i++)
        NV_Ith_S(p.lib, i) = NV_Ith_S(p.fast, i) = random_value();
    return p;
}

static void copy_pair(pair dst, pair src)
{
    for (int i = 0; i < N; i++)
        NV_Ith_S(dst.lib, i) = NV_Ith_S(dst.fast, i) = NV_Ith_S(src.lib, i);
}

static int same_bits(pair p)
{
    return memcmp(NV_DATA_S(p.lib), NV_DATA_S(p.fast), sizeof(double) * N) == 0;
}

static int same_double(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

static void free_pair(pair p)
{
    N_VDestroy(p.lib);
    N_VDestroy(p.fast);
}

static const double coefs[] = {1.0, -1.0, 0.0, 0.5, -0.5, 2.3, -2.3, 1e-7, 3.7e5};
#define N_COEFS ((int)(sizeof coefs / sizeof coefs[0]))

static void check_linear_sum(void)
{
    pair x = new_pair(), y = new_pair(), z = new_pair(), x0 = new_pair(), y0 = new_pair();
    copy_pair(x0, x);
    copy_pair(y0, y);
    for (int ia = 0; ia < N_COEFS; ia++)
        for (int ib = 0; ib < N_COEFS; ib++)
            for (int alias = 0; alias < 3; alias++) { /* z apart, z == x, z == y */
                double a = coefs[ia], b = coefs[ib];
                copy_pair(x, x0);
                copy_pair(y, y0);
                pair out = alias == 0 ? z : alias == 1 ? x : y;
                N_VLinearSum(a, x.lib, b, y.lib, out.lib);
                N_VLinearSum(a, x.fast, b, y.fast, out.fast);
                CHECK(same_bits(out), "N_VLinearSum(%g, x, %g, y) alias %d", a, b, alias);
            }
    free_pair(x);
    free_pair(y);
    free_pair(z);
    free_pair(x0);
    free_pair(y0);
}

static void check_elementwise(void)
{
    pair x = new_pair(), y = new_pair(), z = new_pair();
    for (int k = 0; k < N_COEFS; k++) {
        double c = coefs[k];
        N_VScale(c, x.lib, z.lib);
        N_VScale(c, x.fast, z.fast);
        CHECK(same_bits(z), "N_VScale(%g)", c);
        N_VConst(c, z.lib);
        N_VConst(c, z.fast);
        CHECK(same_bits(z), "N_VConst(%g)", c);
        N_VAddConst(x.lib, c, z.lib);
        N_VAddConst(x.fast, c, z.fast);
        CHECK(same_bits(z), "N_VAddConst(%g)", c);
        N_VCompare(fabs(c), x.lib, z.lib);
        N_VCompare(fabs(c), x.fast, z.fast);
        CHECK(same_bits(z), "N_VCompare(%g)", c);
    }
    copy_pair(z, x);
    N_VScale(-2.3, z.lib, z.lib); /* in place */
    N_VScale(-2.3, z.fast, z.fast);
    CHECK(same_bits(z), "N_VScale in place");
    N_VProd(x.lib, y.lib, z.lib);
    N_VProd(x.fast, y.fast, z.fast);
    CHECK(same_bits(z), "N_VProd");
    N_VAbs(x.lib, z.lib);
    N_VAbs(x.fast, z.fast);
    CHECK(same_bits(z), "N_VAbs");
    N_VAddConst(z.lib, 1e-3, y.lib); /* no zeros: N_VDiv and N_VInv stay finite */
    N_VAddConst(z.fast, 1e-3, y.fast);
    N_VDiv(x.lib, y.lib, z.lib);
    N_VDiv(x.fast, y.fast, z.fast);
    CHECK(same_bits(z), "N_VDiv");
    N_VInv(y.lib, z.lib);
    N_VInv(y.fast, z.fast);
    CHECK(same_bits(z), "N_VInv");
    int ok_lib = N_VInvTest(x.lib, z.lib), ok_fast = N_VInvTest(x.fast, z.fast);
    CHECK(ok_lib == ok_fast && same_bits(z), "N_VInvTest (with zeros): %d vs %d", ok_lib, ok_fast);
    ok_lib = N_VInvTest(y.lib, z.lib);
    ok_fast = N_VInvTest(y.fast, z.fast);
    CHECK(ok_lib == ok_fast && ok_fast && same_bits(z), "N_VInvTest (no zeros)");
    CHECK(same_double(N_VDotProd(x.lib, y.lib), N_VDotProd(x.fast, y.fast)), "N_VDotProd");
    CHECK(same_double(N_VMaxNorm(x.lib), N_VMaxNorm(x.fast)), "N_VMaxNorm");
    CHECK(same_double(N_VMin(x.lib), N_VMin(x.fast)), "N_VMin");
    CHECK(same_double(N_VWrmsNorm(x.lib, y.lib), N_VWrmsNorm(x.fast, y.fast)), "N_VWrmsNorm");
    CHECK(same_double(N_VWSqrSumLocal(x.lib, y.lib), N_VWSqrSumLocal(x.fast, y.fast)),
          "N_VWSqrSumLocal");
    N_VConst(0.0, z.lib);
    N_VConst(0.0, z.fast);
    CHECK(same_double(N_VWrmsNorm(z.lib, y.lib), N_VWrmsNorm(z.fast, y.fast)),
          "N_VWrmsNorm of zero");
    free_pair(x);
    free_pair(y);
    free_pair(z);
}

/* The fused operations against SUNDIALS' fallbacks (the library's vectors
 * have them disabled, as CVODE's vectors had). */
static void check_fused(void)
{
    pair x[NVEC], y[NVEC], z = new_pair(), z0 = new_pair();
    N_Vector xl[NVEC], xf[NVEC], yl[NVEC], yf[NVEC];
    for (int i = 0; i < NVEC; i++) {
        x[i] = new_pair();
        y[i] = new_pair();
        xl[i] = x[i].lib;
        xf[i] = x[i].fast;
        yl[i] = y[i].lib;
        yf[i] = y[i].fast;
    }
    double c[NVEC];
    for (int trial = 0; trial < 40; trial++) {
        int nvec = 1 + trial % NVEC;
        for (int i = 0; i < nvec; i++)
            c[i] = coefs[(trial * 7 + i * 3) % N_COEFS] * (trial % 3 ? 1.0 : uniform());
        N_VLinearCombination(nvec, c, xl, z.lib);
        N_VLinearCombination(nvec, c, xf, z.fast);
        CHECK(same_bits(z), "N_VLinearCombination nvec %d", nvec);
        /* X[0] == z, as CVODE's predictor does. */
        copy_pair(z0, z);
        N_Vector keep_l = xl[0], keep_f = xf[0];
        xl[0] = z.lib;
        xf[0] = z.fast;
        N_VLinearCombination(nvec, c, xl, z.lib);
        N_VLinearCombination(nvec, c, xf, z.fast);
        CHECK(same_bits(z), "N_VLinearCombination in place nvec %d", nvec);
        xl[0] = keep_l;
        xf[0] = keep_f;
        copy_pair(z, z0);
        /* Z_i = a_i x + Y_i, apart and in place. */
        N_Vector zl[NVEC], zf[NVEC];
        pair zz[NVEC];
        for (int i = 0; i < nvec; i++) {
            zz[i] = new_pair();
            zl[i] = zz[i].lib;
            zf[i] = zz[i].fast;
        }
        N_VScaleAddMulti(nvec, c, z.lib, yl, zl);
        N_VScaleAddMulti(nvec, c, z.fast, yf, zf);
        for (int i = 0; i < nvec; i++)
            CHECK(same_bits(zz[i]), "N_VScaleAddMulti nvec %d, vector %d", nvec, i);
        N_VScaleAddMulti(nvec, c, z.lib, yl, yl);
        N_VScaleAddMulti(nvec, c, z.fast, yf, yf);
        for (int i = 0; i < nvec; i++)
            CHECK(same_bits(y[i]), "N_VScaleAddMulti in place nvec %d, vector %d", nvec, i);
        N_VScaleVectorArray(nvec, c, yl, zl);
        N_VScaleVectorArray(nvec, c, yf, zf);
        for (int i = 0; i < nvec; i++)
            CHECK(same_bits(zz[i]), "N_VScaleVectorArray nvec %d, vector %d", nvec, i);
        for (int i = 0; i < nvec; i++)
            free_pair(zz[i]);
    }
    for (int i = 0; i < NVEC; i++) {
        free_pair(x[i]);
        free_pair(y[i]);
    }
    free_pair(z);
    free_pair(z0);
}

/* CVODE makes its vectors by cloning the initial state's. */
static void check_clone(void)
{
    pair p = new_pair();
    N_Vector c = N_VClone(p.fast);
    CHECK(c && c->ops->nvlinearsum == p.fast->ops->nvlinearsum &&
              c->ops->nvwrmsnorm == p.fast->ops->nvwrmsnorm &&
              c->ops->nvlinearsum != p.lib->ops->nvlinearsum,
          "a clone keeps the optimised operations");
    if (c) N_VDestroy(c);
    free_pair(p);
}

int main(void)
{
    if (SUNContext_Create(NULL, &ctx) != 0) return 1;
    static const int lengths[] = {1, 2, 3, 7, 8, 9, 13, 16, 19, 23, 31, 33, N_MAX};
    int sets = 0;
    for (isa = 0; isa < TVSIM__ISA_COUNT; isa++) {
        if (!tvsim__output_isa_supported(isa)) continue;
        sets++;
        for (size_t l = 0; l < sizeof lengths / sizeof lengths[0]; l++) {
            N = lengths[l];
            int failed = tu_failed;
            check_linear_sum();
            check_elementwise();
            check_fused();
            check_clone();
            CHECK(tu_failed == failed, "instruction set %d, length %d: the bits differ", isa, N);
        }
    }
    CHECK(sets >= 1, "instruction sets checked: %d", sets);
    /* The default is the widest the CPU has. */
    N_Vector v = N_VNew_Serial(3, ctx), w = N_VNew_Serial(3, ctx);
    tvsim__nvector_fast_ops(v);
    int widest = tvsim__nvector_fast_ops_isa(w, -1);
    CHECK(widest >= 0 && tvsim__output_isa_supported(widest) &&
              v->ops->nvlinearsum == w->ops->nvlinearsum,
          "default operations: the widest set (%d)", widest);
    for (int i = widest + 1; i < TVSIM__ISA_COUNT; i++)
        CHECK(!tvsim__output_isa_supported(i), "set %d is wider than the default", i);
    CHECK(tvsim__nvector_fast_ops_isa(NULL, 0) == -1, "no vector: -1");
    N_VDestroy(v);
    N_VDestroy(w);
    SUNContext_Free(&ctx);
    return tu_finish();
}
