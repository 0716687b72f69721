/* Option parsing and terminal progress for the tvsim commands (cmd_common.h). */
#include "cmd_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

void tvsim__cli_reset(void)
{
    optind = 1;
    opterr = 0;
}

int tvsim__cli_next(const char *cmd, int argc, char **argv, const char *shortopts,
                    const struct option *longopts)
{
    char spec[64];
    snprintf(spec, sizeof spec, ":%s", shortopts); /* ':' tells a missing value from unknown */
    opterr = 0;
    optopt = 0;
    int c = getopt_long(argc, argv, spec, longopts, NULL);
    if (c != '?' && c != ':') return c;
    char name[80];
    const char *arg = optind > 0 && optind <= argc ? argv[optind - 1] : "";
    if (optopt && optopt != '-' && !(arg[0] == '-' && arg[1] == '-'))
        snprintf(name, sizeof name, "-%c", optopt);
    else
        snprintf(name, sizeof name, "%.*s", (int)strcspn(arg, "="), arg);
    if (c == ':')
        fprintf(stderr, "tvsim %s: option \"%s\" needs a value (see tvsim %s --help)\n", cmd, name,
                cmd);
    else
        fprintf(stderr, "tvsim %s: unknown option \"%s\" (see tvsim %s --help)\n", cmd, name, cmd);
    return '?';
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void tvsim__progress_begin(tvsim__progress *p, const char *what)
{
    memset(p, 0, sizeof *p);
    p->what = what;
    p->enabled = isatty(STDERR_FILENO);
    p->delay = 1.0;
    const char *d = getenv("TVSIM_PROGRESS_DELAY");
    if (d && *d) {
        char *end;
        double v = strtod(d, &end);
        if (!*end && v >= 0 && v < 1e6) p->delay = v;
    }
    p->start = now();
    p->last = -1.0;
}

void tvsim__progress_update(tvsim__progress *p, double fraction, const char *detail)
{
    if (!p->enabled) return;
    double t = now();
    if (t - p->start < p->delay || (p->shown && t - p->last < 0.1)) return;
    if (fraction < 0) fraction = 0;
    if (fraction > 1) fraction = 1;
    enum { WIDTH = 30 };
    char bar[WIDTH + 1];
    int full = (int)(fraction * WIDTH + 0.5);
    for (int i = 0; i < WIDTH; i++)
        bar[i] = i < full ? '#' : '.';
    bar[WIDTH] = '\0';
    fprintf(stderr, "\r%s [%s] %3.0f %% %s\033[K", p->what, bar, 100.0 * fraction,
            detail ? detail : "");
    fflush(stderr);
    p->last = t;
    p->shown = 1;
}

void tvsim__progress_end(tvsim__progress *p)
{
    if (p->enabled && p->shown) {
        fputs("\r\033[K", stderr);
        fflush(stderr);
    }
    p->shown = 0;
}
