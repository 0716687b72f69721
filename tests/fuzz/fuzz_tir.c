/* libFuzzer harness: the TYDEX/TNO .tir reader (core/src/tir.c), and the tyre
 * it reads evaluated at a few operating points (tests/fuzz/README.md). */
#include <stddef.h>
#include <stdint.h>

#include "tvsim/physics.h"
#include "tvsim/tir.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    tvsim_mf_tire tire;
    tvsim_error err = {0};
    if (tvsim_tir_parse((const char *)data, size, "fuzz.tir", &tire, &err) != TVSIM_OK) return 0;
    /* A tyre that parsed is used by the model: its forces must be computable
     * without a crash at any load and slip (the values may be anything). */
    static const double fz[] = {0.0, 1000.0, 4000.0, 12000.0};
    static const double slip[] = {-1.0, -0.1, 0.0, 0.05, 0.5};
    for (size_t i = 0; i < sizeof fz / sizeof fz[0]; i++)
        for (size_t k = 0; k < sizeof slip / sizeof slip[0]; k++) {
            tvsim_tire_force f = tvsim_mf_forces(&tire, slip[k], slip[4 - k], 0.0, fz[i], 1.0);
            tvsim_tire_force p = tvsim_mf_forces_pure(&tire, slip[k], 0.0, 0.0, fz[i], 1.0);
            double kxk = 0.0, kya = 0.0;
            tvsim_mf_slip_stiffness(&tire, fz[i], 0.0, &kxk, &kya);
            volatile double sink = f.fx + f.fy + p.fx + p.fy + kxk + kya +
                                   tvsim_mf_rolling_moment(&tire, fz[i], f.fx, 10.0, 0.0);
            (void)sink;
        }
    return 0;
}
