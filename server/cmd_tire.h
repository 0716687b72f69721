/* `tvsim tire`: evaluate a .tir tyre alone (server/cmd_tire.c). */
#ifndef TVSIM_CMD_TIRE_H
#define TVSIM_CMD_TIRE_H

/* argv[0] is "tire". Returns the process exit code (0, or 2 for bad arguments
 * or a bad file). */
int tvsim__cmd_tire(int argc, char **argv);

#endif
