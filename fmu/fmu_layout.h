/* What the FMU exporter (server/cmd_fmu.c) and the FMU (fmu/fmu.c) agree on:
 * the variables of a session in value-reference order and the GUID. Both
 * derive them from the same scenario text, so they always match.
 *
 * Real value references (docs/outputs.md, "FMU"):
 *   0 .. I-1          inputs "input.<name>", in tvsim_session_input_name order
 *   I .. I+C-2        output channels 1 .. C-1 (channel 0, t, is the FMU's time)
 *   I+C-1 .. 2I+C-2   parameters "initial.<input>", the inputs' initial values */
#ifndef TVSIM_FMU_LAYOUT_H
#define TVSIM_FMU_LAYOUT_H

#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "tvsim/tvsim.h"

/* Inputs are "input.<name>": a session input may share its name with a channel
 * (steer is both what the driver asks and what the wheels get). */
#define TVSIM__FMU_INPUT_PREFIX "input."
#define TVSIM__FMU_PARAM_PREFIX "initial."

static inline size_t tvsim__fmu_n_inputs(const tvsim_session *s)
{
    return tvsim_session_input_count(s);
}

static inline size_t tvsim__fmu_n_outputs(const tvsim_session *s)
{
    size_t c = tvsim_session_channel_count(s);
    return c ? c - 1 : 0;
}

static inline size_t tvsim__fmu_n_vars(const tvsim_session *s)
{
    return 2 * tvsim__fmu_n_inputs(s) + tvsim__fmu_n_outputs(s);
}

/* GUID: two FNV-1a 64-bit hashes of the scenario text (different offsets),
 * printed as {8-4-4-4-12} hex. */
static inline void tvsim__fmu_guid(const char *text, size_t len, char *buf, size_t size)
{
    uint64_t a = 0xcbf29ce484222325ull, b = 0x84222325cbf29ce4ull;
    for (size_t i = 0; i < len; i++) {
        a = (a ^ (unsigned char)text[i]) * 0x100000001b3ull;
        b = (b ^ (unsigned char)text[len - 1 - i]) * 0x100000001b3ull;
    }
    snprintf(buf, size, "{%08x-%04x-%04x-%04x-%04x%08x}", (unsigned)(a >> 32),
             (unsigned)(a >> 16) & 0xffffu, (unsigned)a & 0xffffu, (unsigned)(b >> 48),
             (unsigned)(b >> 32) & 0xffffu, (unsigned)b);
}

#endif
