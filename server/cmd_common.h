/* What the tvsim commands share: option parsing with getopt_long (so
 * `--opt value` and `--opt=value` both work, and an unknown option is an error
 * that names it), and progress on a terminal. */
#ifndef TVSIM_CMD_COMMON_H
#define TVSIM_CMD_COMMON_H

#include <getopt.h>

#define TVSIM__EXIT_INVALID 2
#define TVSIM__EXIT_SIMFAIL 3

/* The next option of `tvsim CMD` (argv[0] is CMD), as getopt_long returns it;
 * an unknown option or one without its value is reported on stderr, naming
 * it and the command, and returns '?'. Call tvsim__cli_reset() first. */
int tvsim__cli_next(const char *cmd, int argc, char **argv, const char *shortopts,
                    const struct option *longopts);
void tvsim__cli_reset(void);

/* Progress on stderr, only when stderr is a terminal and the work has taken
 * longer than a second (TVSIM_PROGRESS_DELAY overrides the second, for tests):
 * "tvsim run: 42 % (2.5 of 6 s)". At most ten updates a second. */
typedef struct tvsim__progress {
    const char *what;
    int enabled;
    double start, last, delay; /* monotonic s */
    int shown;
} tvsim__progress;

void tvsim__progress_begin(tvsim__progress *p, const char *what);
/* fraction done in [0, 1] and a short detail ("2.5 of 6 s"). */
void tvsim__progress_update(tvsim__progress *p, double fraction, const char *detail);
/* Clear the line if anything was shown. */
void tvsim__progress_end(tvsim__progress *p);

#endif
