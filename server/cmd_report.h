/* `tvsim report`: the validation report (cmd_report.c, docs/report.md). */
#ifndef TVSIM_CMD_REPORT_H
#define TVSIM_CMD_REPORT_H

#include <stddef.h>

/* argv[0] is "report". Returns the process exit code. */
int tvsim__cmd_report(int argc, char **argv);

/* Writes DIR/index.html from the scenarios in SCENARIO_DIR: 0 when every
 * figure passes, 1 when one fails, a negative code with a message in msg. */
int tvsim__report_write(const char *scenario_dir, const char *out_dir, char *msg, size_t cap);

/* The report in memory, for the CLI above and `tvsim serve` (serve_report.c). */
#define TVSIM__REPORT_MAX_CASES 16

typedef struct tvsim__report_case {
    char id[32];     /* the section's anchor in the page ("ntu-tb") */
    char title[160]; /* its heading */
    int pass;        /* every figure of the section within its criterion */
} tvsim__report_case;

typedef struct tvsim__report_result {
    char *html; /* the self-contained page (malloc'd), len bytes */
    size_t len;
    int n_pass, n_fail; /* figures */
    int n_runs;         /* scenarios the report runs */
    int n_not_run;      /* of them, the ones that could not run (named on the page) */
    int n_cases;
    tvsim__report_case cases[TVSIM__REPORT_MAX_CASES];
} tvsim__report_result;

typedef struct tvsim__report_hooks {
    void (*progress)(void *ctx, int done, int total); /* after each scenario */
    int (*cancelled)(void *ctx);                      /* nonzero: stop soon */
    void *ctx;
    int quiet; /* 1: no messages on stderr (the server reports on the page) */
} tvsim__report_hooks;

/* Runs the report's scenarios from scenario_dir (which the caller chose: the
 * server passes its own --scenarios-dir, never a client's path) and builds
 * the page into out. hooks may be NULL. Returns 0 (all pass), 1 (a figure
 * fails), -2 when cancelled, -1 on failure; msg says which. On success the
 * caller frees out with tvsim__report_result_free(). Reentrant: no globals. */
int tvsim__report_build(const char *scenario_dir, const tvsim__report_hooks *hooks,
                        tvsim__report_result *out, char *msg, size_t cap);
void tvsim__report_result_free(tvsim__report_result *r);

#endif
