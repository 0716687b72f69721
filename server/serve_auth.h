/* Access control of tvsim serve (docs/security.md): API keys and their roles, the
 * audit log, and quotas per key. Shared by the server (serve_*.c) and `tvsim keys`
 * (cmd_keys.c). Not a public API. */
#ifndef TVSIM_SERVE_AUTH_H
#define TVSIM_SERVE_AUTH_H

#include <stddef.h>

#define TVSIM__KEY_PREFIX   "tvsk_"
#define TVSIM__KEY_CHARS    48 /* "tvsk_" + 43 base64url characters (32 random bytes) */
#define TVSIM__KEY_HASH_HEX 64 /* SHA-256, lowercase hex */

/* Roles, ordered: each may do what the ones below it may. */
enum {
    TVSIM__ROLE_NONE = 0,
    TVSIM__ROLE_VIEWER = 1,
    TVSIM__ROLE_RUNNER = 2,
    TVSIM__ROLE_ADMIN = 3
};

/* "viewer" -> TVSIM__ROLE_VIEWER ...; TVSIM__ROLE_NONE for anything else. */
int tvsim__auth_role_parse(const char *name);
const char *tvsim__auth_role_name(int role);
/* Key names: 1..64 of letters, digits, '_', '-', '.', starting with a letter or digit. */
int tvsim__auth_key_name_ok(const char *name);
/* A new random key (getrandom): out gets TVSIM__KEY_CHARS characters and a NUL. */
int tvsim__auth_new_key(char *out, size_t cap);
/* The SHA-256 of key as lowercase hex (out: 65 bytes). 0, or -1 on failure. */
int tvsim__auth_hash(const char *key, size_t len, char *out);
/* One audit line (a JSON object) to f: time, key, remote, action, object, result.
 * key, remote and object may be NULL (written as null). Thread-safe per line. */
void tvsim__auth_audit_line(void *file, const char *key, const char *remote, const char *action,
                            const char *object, const char *result);

#endif /* TVSIM_SERVE_AUTH_H */
