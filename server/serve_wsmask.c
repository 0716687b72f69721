/* Unmasked client frames (RFC 6455 §5.1: "a server MUST close the connection upon
 * receiving a frame that is not masked"; §7.4.1: 1002 protocol error).
 *
 * libwebsockets 4.1 (Debian's) accepts unmasked frames from clients and exposes no
 * way to see a frame's mask bit, so the server reads the frame headers itself: it
 * interposes recv() and SSL_read(), the two calls lws reads a connection with, and
 * for the sockets of established tvsim.v1 WebSockets (registered here by the
 * service thread) follows the byte stream frame by frame. A header without the mask
 * bit marks the socket; the connection's next message (serve_conn.c) or the next
 * housekeeping tick closes it with 1002. Other sockets (HTTP, the PostgreSQL
 * connections of other threads) pass through untouched after one atomic load. */
#define _GNU_SOURCE
#include "serve_internal.h"

#include <dlfcn.h>
#include <openssl/ssl.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <sys/socket.h>
#include <sys/types.h>

#define TVSIM__WSMASK_FDS 65536 /* sockets above this are not followed */

enum { TVSIM__HDR0, TVSIM__HDR1, TVSIM__EXTLEN, TVSIM__MASKKEY, TVSIM__PAYLOAD };

/* Per socket; the parser fields are used by the service thread only (lws reads
 * there), tracked and unmasked are atomic so other threads may look. */
typedef struct tvsim__wsmask {
    atomic_int tracked;
    atomic_int unmasked;
    int state;
    int need;         /* bytes left of the extended length or the mask key */
    uint64_t ext_len; /* the extended length collected so far */
    uint64_t payload; /* payload bytes left of the current frame */
} tvsim__wsmask;

static tvsim__wsmask tvsim__wsm[TVSIM__WSMASK_FDS];

void tvsim__serve_wsmask_track(int fd, int on)
{
    if (fd < 0 || fd >= TVSIM__WSMASK_FDS) return;
    tvsim__wsmask *m = &tvsim__wsm[fd];
    atomic_store(&m->tracked, 0);
    m->state = TVSIM__HDR0;
    m->need = 0;
    m->ext_len = m->payload = 0;
    atomic_store(&m->unmasked, 0);
    if (on) atomic_store(&m->tracked, 1);
}

int tvsim__serve_wsmask_unmasked(int fd)
{
    if (fd < 0 || fd >= TVSIM__WSMASK_FDS) return 0;
    return atomic_load(&tvsim__wsm[fd].unmasked);
}

/* Follows the frames in n bytes just read from a tracked socket. */
static void tvsim__wsmask_feed(tvsim__wsmask *m, const unsigned char *p, size_t n)
{
    size_t i = 0;
    while (i < n && !atomic_load_explicit(&m->unmasked, memory_order_relaxed)) {
        switch (m->state) {
        case TVSIM__HDR0: /* FIN, RSV, opcode: lws checks them */
            i++;
            m->state = TVSIM__HDR1;
            break;
        case TVSIM__HDR1: {
            unsigned char b = p[i++];
            if (!(b & 0x80)) {
                atomic_store(&m->unmasked, 1);
                return;
            }
            unsigned len7 = b & 0x7f;
            m->ext_len = 0;
            if (len7 == 126 || len7 == 127) {
                m->need = len7 == 126 ? 2 : 8;
                m->state = TVSIM__EXTLEN;
            } else {
                m->payload = len7;
                m->need = 4;
                m->state = TVSIM__MASKKEY;
            }
            break;
        }
        case TVSIM__EXTLEN:
            m->ext_len = m->ext_len << 8 | p[i++];
            if (--m->need == 0) {
                m->payload = m->ext_len;
                m->need = 4;
                m->state = TVSIM__MASKKEY;
            }
            break;
        case TVSIM__MASKKEY: {
            size_t take = n - i < (size_t)m->need ? n - i : (size_t)m->need;
            i += take;
            m->need -= (int)take;
            if (m->need == 0) m->state = m->payload ? TVSIM__PAYLOAD : TVSIM__HDR0;
            break;
        }
        default: { /* TVSIM__PAYLOAD */
            uint64_t left = (uint64_t)(n - i);
            uint64_t take = left < m->payload ? left : m->payload;
            i += (size_t)take;
            m->payload -= take;
            if (m->payload == 0) m->state = TVSIM__HDR0;
            break;
        }
        }
    }
}

static void tvsim__wsmask_seen(int fd, const void *buf, ssize_t got)
{
    if (got <= 0 || fd < 0 || fd >= TVSIM__WSMASK_FDS) return;
    tvsim__wsmask *m = &tvsim__wsm[fd];
    if (!atomic_load_explicit(&m->tracked, memory_order_acquire)) return;
    tvsim__wsmask_feed(m, buf, (size_t)got);
}

/* The interposed calls: the executable's definitions come before libc's and
 * libssl's in symbol lookup, so libwebsockets' calls land here. */
static ssize_t (*tvsim__real_recv)(int, void *, size_t, int);
static int (*tvsim__real_ssl_read)(SSL *, void *, int);
static pthread_once_t tvsim__wsmask_once = PTHREAD_ONCE_INIT;

static void tvsim__wsmask_resolve(void)
{
    /* POSIX's way to store dlsym's object pointer as a function pointer. */
    *(void **)&tvsim__real_recv = dlsym(RTLD_NEXT, "recv");
    *(void **)&tvsim__real_ssl_read = dlsym(RTLD_NEXT, "SSL_read");
}

ssize_t recv(int fd, void *buf, size_t len, int flags)
{
    pthread_once(&tvsim__wsmask_once, tvsim__wsmask_resolve);
    ssize_t got = tvsim__real_recv(fd, buf, len, flags);
    if (!(flags & MSG_PEEK)) tvsim__wsmask_seen(fd, buf, got);
    return got;
}

int SSL_read(SSL *ssl, void *buf, int num)
{
    pthread_once(&tvsim__wsmask_once, tvsim__wsmask_resolve);
    int got = tvsim__real_ssl_read(ssl, buf, num);
    if (got > 0) tvsim__wsmask_seen(SSL_get_fd(ssl), buf, got);
    return got;
}
