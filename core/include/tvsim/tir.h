/* Reading TYDEX/TNO .tir tyre property files into a Magic Formula tyre
 * (tvsim_mf_tire, physics.h). docs/tyres.md lists the sections and keywords
 * that are kept, the ones that are read and ignored (and why), the units and
 * the defaults of optional coefficients.
 *
 * The reader works on text in memory: the server never opens a path a client
 * names. tvsim_tir_load() is the file-reading wrapper for the CLI.
 */
#ifndef TVSIM_TIR_H
#define TVSIM_TIR_H

#include <stddef.h>

#include "tvsim/physics.h"
#include "tvsim/tvsim.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TVSIM_TIR_MAX_BYTES (1u << 20) /* a .tir file is a few kB; refuse more than 1 MiB */
#define TVSIM_TIR_MAX_LINE  1024       /* characters in one line, without the newline */

/* Parse len bytes of .tir text (need not be NUL-terminated). name is used in
 * messages ("tyre.tir:57: PDY1: not a number"). On success *out holds the
 * tyre in SI units with its defaulted optional keywords listed; on failure it
 * returns TVSIM_ESCENARIO, *out is left at the defaults and err (if not NULL)
 * names the line and keyword; err->path is empty. Never crashes on any input. */
int tvsim_tir_parse(const char *text, size_t len, const char *name, tvsim_mf_tire *out,
                    tvsim_error *err);

/* Read a file (at most TVSIM_TIR_MAX_BYTES) and parse it, naming it by path in
 * messages. TVSIM_EIO when it cannot be read. */
int tvsim_tir_load(const char *path, tvsim_mf_tire *out, tvsim_error *err);

/* "MF 5.2 (PAC2002)", "MF 6.1", "MF 6.2". */
const char *tvsim_mf_version_name(tvsim_mf_version version);

#ifdef __cplusplus
}
#endif

#endif /* TVSIM_TIR_H */
