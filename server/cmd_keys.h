/* `tvsim keys add|list|revoke`: API keys in the job store (cmd_keys.c). */
#ifndef TVSIM_CMD_KEYS_H
#define TVSIM_CMD_KEYS_H

int tvsim__cmd_keys(int argc, char **argv);

#endif
