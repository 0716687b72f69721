/* Output files of the CLI and the server: CSV with round-trip numbers, channel
 * selection, and MAT-files (libmatio, when the build has it). docs/outputs.md
 * describes the formats. */
#ifndef TVSIM_SERVER_OUT_H
#define TVSIM_SERVER_OUT_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include <cjson/cJSON.h>

#include "tvsim/json.h" /* tvsim_format_double */
#include "tvsim/tvsim.h"

/* Whole traces in memory, one column of doubles per channel (a MAT-file needs
 * every column's length before it writes it). */
typedef struct tvsim__trace {
    size_t n_channels;
    char **names; /* channel names */
    char **units; /* their units */
    size_t rows, cap;
    double **cols; /* cols[c][r] */
} tvsim__trace;

int tvsim__trace_init(tvsim__trace *tr, size_t n, const char *const *names,
                      const char *const *units);
/* Append one sample of n_channels values. */
int tvsim__trace_append(tvsim__trace *tr, const double *row);
void tvsim__trace_free(tvsim__trace *tr);

/* The channels of a session named in a comma-separated list (NULL or "" means
 * every channel), as indices into the session's sample rows. On an unknown name
 * returns TVSIM_EINVAL and writes the reason (with a suggestion) into err. *idx
 * is malloc'd. */
/* The session's channel name closest to name within two edits, for a "did you
 * mean" (it points into the session), or NULL. */
const char *tvsim__channel_suggest(const tvsim_session *s, const char *name);
int tvsim__select_channels(const tvsim_session *s, const char *list, size_t **idx, size_t *n,
                           char *err, size_t err_size);

/* CSV: the header row of names and, with units_row, a second row of units. */
/* 1 when a spreadsheet would read the cell as a formula: it begins with = + - @,
 * a tab or a carriage return and is not a number (OWASP "CSV Injection"). Such a
 * cell is written quoted with a leading apostrophe. */
int tvsim__csv_formula(const char *s);
void tvsim__csv_header(FILE *f, const tvsim__trace *tr, int units_row);
void tvsim__csv_row(FILE *f, const double *row, size_t n);

/* MAT-files. version is 5 or 73 (7.3, HDF5-based). */
#define TVSIM__MAT_ENOTBUILT (-100) /* this build has no libmatio */
#define TVSIM__MAT_ENOVER    (-101) /* libmatio here cannot write that version */

/* 1 when the build has libmatio. */
int tvsim__mat_available(void);
/* 1 when libmatio can write that version here (7.3 needs HDF5 in libmatio). */
int tvsim__mat_version_supported(int version);

/* One run: a variable per channel (its name made a valid MATLAB name), a column
 * vector of doubles each; `units` (a struct: variable name -> unit) and
 * `scenario` (the JSON text). Returns 0 or a negative code with err filled. */
int tvsim__mat_write_run(const char *path, int version, const tvsim__trace *tr,
                         const char *scenario_json, char *err, size_t err_size);

/* A JSON document as a MAT-file: each member of the top-level object becomes a
 * variable; objects become structs, arrays of numbers column vectors, arrays of
 * objects struct arrays (1 x N), strings char arrays, null an empty matrix. */
int tvsim__mat_write_json(const char *path, int version, const cJSON *doc, char *err,
                          size_t err_size);

/* The same into memory: *data (malloc'd) and *len. */
int tvsim__mat_json_bytes(int version, const cJSON *doc, char **data, size_t *len, char *err,
                          size_t err_size);

/* A valid MATLAB name for s: letters, digits and '_', starting with a letter,
 * at most 63 characters. Writes into buf (64 bytes). */
void tvsim__mat_name(char *buf, size_t size, const char *s);

/* Batch results (docs/rest.md): traces in long form, one row per sample of
 * every run ("run,t,<channels>"), from the stored result objects; and the JSON
 * results document as a MAT-file in memory. */
char *tvsim__results_traces_csv(size_t n, const long *index, const char *const *result_json);
int tvsim__results_mat(const char *json_text, int version, char **data, size_t *len, char *err,
                       size_t err_size);

/* A zip archive of stored (uncompressed) entries, as the FMU is: written by us
 * (CRC-32 and the PKWARE headers, APPNOTE 6.3) so that export needs neither
 * zlib nor a zip tool. Names are ASCII paths with '/'. */
typedef struct tvsim__zip_entry {
    const char *name;
    const void *data;
    size_t len;
    int executable; /* unix mode 0755 instead of 0644 */
} tvsim__zip_entry;

uint32_t tvsim__crc32(const void *data, size_t len);
/* Write the archive to path (through a temporary file, renamed at the end). */
int tvsim__zip_write(const char *path, const tvsim__zip_entry *entries, size_t n, char *err,
                     size_t err_size);

#endif
