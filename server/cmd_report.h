/* `tvsim report`: the validation report (cmd_report.c, docs/report.md). */
#ifndef TVSIM_CMD_REPORT_H
#define TVSIM_CMD_REPORT_H

#include <stddef.h>

/* argv[0] is "report". Returns the process exit code. */
int tvsim__cmd_report(int argc, char **argv);

/* Writes DIR/index.html from the scenarios in SCENARIO_DIR; 0 or a negative
 * code, with a message in msg. */
int tvsim__report_write(const char *scenario_dir, const char *out_dir, char *msg, size_t cap);

#endif
