/* Internal types shared by the serve_*.c files. Not a public API.
 *
 * Threads: one lws service thread (owns connections, subscriptions, the session
 * registry and all lws calls), N worker threads (step sessions, run jobs), and a
 * signal thread (sigwait, then lws_cancel_service). Workers talk to the service
 * thread through the mailbox (server.mail_mu) plus lws_cancel_service(); the
 * service thread talks to workers through each session's command queue and the
 * pool's condition variable. No global mutable state: everything hangs off
 * tvsim__serve_server.
 */
#ifndef TVSIM_SERVE_INTERNAL_H
#define TVSIM_SERVE_INTERNAL_H

/* realpath() and friends: X/Open on top of the project's POSIX 2008 baseline. */
#ifndef _XOPEN_SOURCE
#define _XOPEN_SOURCE 700
#endif

#include <libwebsockets.h>
#include <cjson/cJSON.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <limits.h>

#include <tvsim/json.h> /* tvsim_json_print: round-trip numbers */
#include <tvsim/tvsim.h>

#include "serve_auth.h"
#include "serve_store.h"

#ifndef PATH_MAX
#define PATH_MAX 4096
#endif

#define TVSIM__SERVE_PROTOCOL "tvsim.v1"
#define TVSIM__SERVE_ID_LEN   72 /* "s_" + node id (<= 32) + "_" + 32 hex digits + NUL */

/* ---------------------------------------------------------------- options */

typedef struct tvsim_serve_options {
    char host[256];
    int port; /* 0 picks a free port (tests) */
    int workers;
    char data_dir[PATH_MAX];
    char web_dir[PATH_MAX];
    char scenarios_dir[PATH_MAX];
    int max_sessions;           /* server-wide live sessions */
    int max_conn_sessions;      /* live sessions owned by one connection */
    double max_msg_rate_hz;     /* sustained client messages per second per connection */
    double msg_burst;           /* token-bucket depth (messages) */
    size_t max_message_bytes;   /* WebSocket message cap; larger ones close with 1009 */
    size_t max_body_bytes;      /* REST body cap; larger ones get 413 */
    int ring_frames;            /* frames kept per session for subscribers */
    int ring_samples;           /* samples kept per session (bounds memory) */
    double grace_s;             /* a disconnected owner's sessions live this long */
    int max_batch_runs;         /* runs in one batch */
    long max_queued_runs;       /* batch runs waiting, server-wide (429 beyond) */
    int max_pending_runs;       /* POST /runs waiting for a worker (429 beyond) */
    int max_trace_runs;         /* batches with traces may have at most this many runs */
    int max_out_messages;       /* replies queued per connection before it is cut off */
    double max_run_samples;     /* samples one run may compute: duration x sample rate */
    size_t max_trace_bytes;     /* trace data one request may ask for (8 bytes a value) */
    double max_run_wall_s;      /* wall seconds one run may take */
    double max_run_cpu_s;       /* CPU seconds one run may take */
    long max_tick_steps;        /* solver steps per output interval of a live session */
    char cors_origin[256];      /* "" = CORS off; "*" or one origin */
    char allowed_origins[1024]; /* WebSocket Origins beside the server's own (comma list) */
    char allowed_hosts[1024];   /* Host names beside the bound name and loopback */
    int quiet;
    char store[1024];         /* job store URI; "" = DATA_DIR/tvsim.db (docs/deploy.md) */
    int batch_workers;        /* workers that run batch runs; -1 = all, 0 = none */
    double lease_s;           /* a claimed batch run is held this long without a heartbeat */
    char node_id[33];         /* this node's id (several nodes behind a proxy), "" = none */
    char public_url[512];     /* the WebSocket URL clients reach this node by, "" = ours */
    char auth[16];            /* none, required or auto (required once a key exists) */
    char audit_log[PATH_MAX]; /* audit lines go here ("" = stderr) */
    int key_max_sessions;     /* live sessions one API key owns */
    long key_max_queued_runs; /* batch runs of one key waiting in the queue */
    double key_cpu_per_hour;  /* CPU seconds one key's runs may use in an hour */
    int key_max_conns;        /* WebSocket connections of one key */
    double key_recheck_s;     /* open WebSockets' keys are checked against the store this often */
    double heap_trim_s;     /* freed heap memory is returned to the system this often, 0 = never */
    int max_conns_per_addr; /* WebSocket connections from one remote address */
    int max_sessions_per_addr; /* live sessions owned from one remote address */
    char tls_cert[1024];       /* PEM certificate chain: https:// and wss:// (docs/security.md) */
    char tls_key[1024];        /* PEM private key of tls_cert */
} tvsim_serve_options;

/* ------------------------------------------------------------ small utils */

typedef struct tvsim__serve_buf {
    char *data;
    size_t len, cap;
    int oom;
} tvsim__serve_buf;

void tvsim__serve_buf_init(tvsim__serve_buf *b, size_t headroom);
void tvsim__serve_buf_free(tvsim__serve_buf *b);
void tvsim__serve_buf_add(tvsim__serve_buf *b, const char *s, size_t n);
void tvsim__serve_buf_str(tvsim__serve_buf *b, const char *s);
void tvsim__serve_buf_printf(tvsim__serve_buf *b, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
/* v as the shortest decimal that reads back as the same double
 * (tvsim_format_double, docs/outputs.md "Numbers"); null when not finite. */
void tvsim__serve_buf_double(tvsim__serve_buf *b, double v);
/* v with 9 significant digits (null when not finite): only for live JSON frames
 * and stored batch traces, whose size counts (docs/protocol.md "frame",
 * docs/rest.md "Results"); every other number uses tvsim__serve_buf_double. */
void tvsim__serve_buf_double9(tvsim__serve_buf *b, double v);
int tvsim__serve_fmt_double(char *out, double v); /* 9 significant digits; out: 32 bytes */
void tvsim__serve_buf_json_str(tvsim__serve_buf *b, const char *s); /* quoted, escaped */

int64_t tvsim__serve_mono_ns(void);
double tvsim__serve_wall_s(void);
int tvsim__serve_random_hex(char *out, size_t hex_digits); /* out has hex_digits+1 bytes */
int tvsim__serve_utf8_valid(const unsigned char *s, size_t n);
/* Appends a JSON pointer token ("a/b" -> "a~1b") to path. */
void tvsim__serve_path_push(char *path, size_t cap, const char *token);
/* RFC 7386 merge patch: applies patch onto target in place (target takes ownership
 * of nothing; patch is duplicated where needed). */
void tvsim__serve_merge_patch(cJSON *target, const cJSON *patch);
/* Sets the value at a JSON pointer, creating objects on the way. 0 on success. */
int tvsim__serve_json_set_pointer(cJSON *root, const char *pointer, const cJSON *value, char *why,
                                  size_t why_cap);
/* Reads a whole file (at most max bytes). NULL on failure. */
char *tvsim__serve_read_file(const char *path, size_t max, size_t *len);
/* The request-field check of every WebSocket message, REST body and batch: obj's
 * field names must be in known (NULL-terminated) and none repeated. NULL when
 * they are; else the error code ("unknown_field", "duplicate_field", "bad_type")
 * with err filled by the core's tvsim_json_check_fields(): err->path is the
 * field's pointer, err->message reads "/subscribe/rtae: unknown field 'rtae' (did
 * you mean 'rate'?)". path is obj's JSON pointer ("" for the body). */
const char *tvsim__serve_check_fields(const cJSON *obj, const char *path, const char *const *known,
                                      tvsim_error *err);

/* --------------------------------------------------------- access control */

/* Who a request or connection acts for (docs/security.md, access control). */
typedef struct tvsim__serve_who {
    int role;             /* TVSIM__ROLE_*; ADMIN when access control is off */
    int checked;          /* 1: access control was on and the key was checked */
    char key[72];         /* the key's name, "" when access control is off */
    double key_created_s; /* with the name, which key it was (a rotated key is another) */
} tvsim__serve_who;

/* ---------------------------------------------------------------- metrics */

#define TVSIM__SERVE_HIST_BUCKETS 12

typedef struct tvsim__serve_hist {
    _Atomic uint64_t count[TVSIM__SERVE_HIST_BUCKETS + 1]; /* last: +Inf */
    _Atomic uint64_t sum_ns;
} tvsim__serve_hist;

typedef struct tvsim__serve_metrics {
    _Atomic uint64_t sessions_created, sessions_closed, sessions_errored;
    _Atomic uint64_t frames_sent, frames_dropped, samples_sent;
    _Atomic uint64_t ws_messages_in, ws_errors_out, ws_connections_total;
    _Atomic uint64_t ws_slow_disconnects, ws_oversize_closes;
    _Atomic uint64_t http_requests;
    _Atomic uint64_t runs_ok, runs_failed, runs_cancelled, batches_accepted;
    _Atomic uint64_t ticks, sim_us_live; /* simulated microseconds advanced by live sessions */
    _Atomic uint64_t sim_us_runs, run_cpu_ns;
    _Atomic uint64_t batch_runs_done;     /* batch runs this process stored (runs/s) */
    _Atomic uint64_t batch_store_ns;      /* wall time in claim, check and store calls */
    _Atomic uint64_t scenario_cache_hits; /* creates that reused a parsed scenario */
    _Atomic uint64_t heap_trims;          /* malloc_trim passes of the agent thread */
    _Atomic uint64_t heap_trim_ns;        /* wall time spent in them */
    _Atomic uint64_t heap_released;       /* bytes of resident memory they gave back */
    _Atomic uint64_t heap_in_use;         /* heap bytes in use at the last pass (mallinfo2) */
    tvsim__serve_hist run_duration;       /* wall time of one REST or batch run */
    tvsim__serve_hist tick_lateness;      /* how late a live tick started after its due time */
    /* Service-thread-only snapshot for the real-time factor gauge. */
    int64_t rtf_last_ns;
    uint64_t rtf_last_sim_us;
    double rtf_live;
} tvsim__serve_metrics;

void tvsim__serve_hist_add(tvsim__serve_hist *h, int64_t ns);

/* --------------------------------------------------------------- sessions */

struct tvsim__serve_server;
struct tvsim__serve_conn;
struct tvsim__serve_sub;

typedef enum tvsim__serve_pacing {
    TVSIM__PACE_REALTIME = 0, /* wall clock times the speed factor */
    TVSIM__PACE_MAX = 1       /* as fast as the subscribers read */
} tvsim__serve_pacing;

typedef enum tvsim__serve_cmd_kind {
    TVSIM__CMD_SET = 1,
    TVSIM__CMD_PAUSE,
    TVSIM__CMD_RESUME,
    TVSIM__CMD_RESET,
    TVSIM__CMD_STEP,
    TVSIM__CMD_SPEED,
    TVSIM__CMD_ORPHAN, /* owner went away: pause, remember whether it ran */
    TVSIM__CMD_ADOPT   /* owner re-attached: resume if the orphan pause stopped it */
} tvsim__serve_cmd_kind;

typedef struct tvsim__serve_cmd {
    struct tvsim__serve_cmd *next;
    tvsim__serve_cmd_kind kind;
    uint64_t conn_serial; /* who asked: the ack goes there */
    char req_id[400];     /* the request id as JSON text (64 characters escaped), "" = none */
    char req_type[16];
    int nset;
    char (*names)[64]; /* for SET: input names and values */
    double *values;
    double value; /* STEP dt (s), SPEED factor */
    int pacing;   /* SPEED: -1 keep */
} tvsim__serve_cmd;

/* A message for one connection (conn_serial) or all of a session's watchers (0). */
typedef struct tvsim__serve_msg {
    struct tvsim__serve_msg *next;
    uint64_t conn_serial;
    /* 0, or the session's head_seq when it was published: a subscriber of the
     * session gets it only after the frames of every chunk before that (`finished`
     * after the last frame, docs/protocol.md "event"). */
    uint64_t after_seq;
    size_t len;
    unsigned char data[]; /* LWS_PRE bytes of headroom, then len bytes of JSON */
} tvsim__serve_msg;

tvsim__serve_msg *tvsim__serve_msg_new(const char *json, size_t len, uint64_t conn_serial);

typedef struct tvsim__serve_chunk {
    uint64_t seq;
    uint32_t epoch; /* bumps on reset: sample indices restart */
    int64_t k0;     /* index of the first sample: t = k / sample_rate */
    size_t n;       /* samples */
    double *data;   /* n * channel_count doubles */
} tvsim__serve_chunk;

typedef enum tvsim__serve_run_state {
    TVSIM__SESSION_RUNNING = 0,
    TVSIM__SESSION_PAUSED,
    TVSIM__SESSION_FINISHED, /* reached its duration; reset starts again */
    TVSIM__SESSION_ERROR     /* the integrator failed; the session is closed */
} tvsim__serve_run_state;

/* What every session of one scenario shows alike: its channels and inputs,
 * made by the first session and shared by the others of the scenario cache's
 * entry (memory per session); immutable, freed by the last holder (any thread). */
typedef struct tvsim__serve_layout {
    atomic_long refs;
    size_t nch, ninputs;
    char **ch_names, **ch_units, **input_names;
    char *channels_json; /* [{"name":..,"unit":..},...] */
    char *inputs_json;   /* [{"name":..,"unit":..,"min":..,"max":..,"value":..},...] */
} tvsim__serve_layout;

void tvsim__serve_layout_release(tvsim__serve_layout *l);

typedef struct tvsim__serve_session {
    /* Immutable after creation. */
    char id[TVSIM__SERVE_ID_LEN];
    char token[TVSIM__SERVE_ID_LEN];
    struct tvsim__serve_server *srv;
    tvsim_session *sim; /* touched only by the worker that is ticking the session */
    size_t nch;
    double sample_rate_hz;
    double duration_s;
    tvsim__serve_layout *layout; /* holds the names and JSON below */
    char **input_names;
    size_t ninputs;
    char *inputs_json;            /* [{"name":..,"unit":..,"min":..,"max":..,"value":..},...] */
    char *channels_json;          /* [{"name":..,"unit":..},...] */
    char **ch_names, **ch_units;  /* copies: the service thread never touches sim */
    char mechanism[64], axle[16]; /* for labels (docs/protocol.md "created"), "" = null */
    char driveline[128];          /* tvsim_scenario_driveline_label() */
    char owner_key[72];           /* the API key that created it, "" = none */
    char owner_addr[64];          /* the address it was created from */

    /* Service thread only. */
    struct tvsim__serve_conn *owner;
    uint64_t owner_serial;
    struct tvsim__serve_sub *subs;
    struct tvsim__serve_session *hash_next;
    int64_t orphan_since_ns; /* 0 while owned */
    int watchable;
    int closing;

    /* Pool lock (pool.mu). */
    long heap_index; /* -1 when not scheduled */
    int64_t due_ns;
    int ticking, detach, wake;

    /* Session lock (mu). */
    pthread_mutex_t mu;
    tvsim__serve_cmd *cmd_head, *cmd_tail;
    int ncmd;
    tvsim__serve_chunk *ring; /* ring_frames slots */
    size_t ring_cap;
    uint64_t head_seq, tail_seq; /* chunks [tail, head) are available */
    size_t ring_samples_used;
    tvsim__serve_msg *out_head, *out_tail;
    int64_t tick_period_ns;
    uint64_t consumed_seq; /* max-pacing: highest cursor of any subscriber */
    int has_subs;
    int pacing_max;       /* mirror of pacing for the service thread */
    char error_text[600]; /* why the session failed (state ERROR) */
    tvsim__serve_run_state state;
    double t_now; /* simulated time reached (s) */
    int in_mailbox;

    /* Worker only (the ticking worker). */
    tvsim__serve_pacing pacing;
    double speed;
    int64_t wall_anchor_ns;
    double sim_anchor_s;
    uint32_t epoch;
    double step_target_s; /* < 0: no single step pending */
    int orphan_paused;    /* the orphan pause stopped a running session */
    size_t core_samples;  /* the core's sample capacity */
    int64_t next_due_ns;
    /* The step under way, acked when it is done (docs/protocol.md "step"). */
    tvsim__serve_cmd *step_cmd;
} tvsim__serve_session;

typedef struct tvsim__serve_create_opts {
    double sample_rate_hz; /* <= 0: the scenario's */
    tvsim__serve_pacing pacing;
    double speed;
    int paused;
    int watchable;
} tvsim__serve_create_opts;

/* Builds a session from a validated scenario (service thread). *layout: the
 * scenario's shared layout, or NULL to make one (then stored there, held by
 * the session; the caller takes its own hold to keep it). */
int tvsim__serve_session_create(struct tvsim__serve_server *srv, tvsim_scenario *sc,
                                const tvsim__serve_create_opts *o, tvsim__serve_layout **layout,
                                tvsim__serve_session **out, tvsim_error *err);

/* Parsed scenarios of live sessions by their text and sample rate (service
 * thread): a create with the same document reuses the parsed scenario, so its
 * sessions share the core's copy of it and their layout. Bounded, least
 * recently used out first; an entry going leaves its sessions as they are. */
#define TVSIM__SCN_CACHE    16
#define TVSIM__SCN_MAX_TEXT (256 * 1024) /* longer documents are not kept */
typedef struct tvsim__serve_scn {
    char *text;
    size_t len;
    uint64_t hash;
    double rate_hz; /* the create's sample_rate, 0 = the scenario's */
    tvsim_scenario *sc;
    tvsim__serve_layout *layout; /* the cache's hold, NULL until a session made one */
    uint64_t used;               /* last use, for the eviction */
} tvsim__serve_scn;

tvsim__serve_scn *tvsim__serve_scn_find(struct tvsim__serve_server *srv, const char *text,
                                        size_t len, double rate_hz);
/* Keeps sc (the entry owns it) and a hold on layout; NULL when not kept (too long,
 * out of memory): the caller still owns sc then. */
tvsim__serve_scn *tvsim__serve_scn_add(struct tvsim__serve_server *srv, const char *text,
                                       size_t len, double rate_hz, tvsim_scenario *sc,
                                       tvsim__serve_layout *layout);
void tvsim__serve_scn_free_all(struct tvsim__serve_server *srv);
void tvsim__serve_session_free(tvsim__serve_session *s);
/* Queues a command (any thread) and wakes the session. Takes ownership of cmd. */
void tvsim__serve_session_command(tvsim__serve_session *s, tvsim__serve_cmd *cmd);
/* One tick on a worker thread; returns the next due time (ns) or -1 to park. */
int64_t tvsim__serve_session_tick(tvsim__serve_session *s, int64_t now_ns);
int tvsim__serve_session_has_input(const tvsim__serve_session *s, const char *name);
int tvsim__serve_session_channel(const tvsim__serve_session *s, const char *name);

/* ------------------------------------------------------------------- pool */

/* A synchronous run for POST /runs, finished on a worker and delivered back. */
/* What a REST job's scenario_json holds when a worker takes it. */
enum {
    TVSIM__JOB_SCENARIO = 0, /* a scenario ready to run */
    TVSIM__JOB_RUN = 1,      /* a POST /runs body: parse and check it, then run */
    TVSIM__JOB_VALIDATE = 2  /* a POST /validate body: parse and check it, no run */
};

typedef struct tvsim__serve_job {
    struct tvsim__serve_job *next;
    int kind;           /* TVSIM__JOB_* (submit_batch aside) */
    int holds_parse;    /* worker side: the job holds one of the pool's parse slots */
    int submit_batch;   /* 1: scenario_json is a POST /batches body to validate and store */
    char location[128]; /* the batch's URL, for the 202 */
    char *scenario_json;
    size_t scenario_len;
    char *options_json; /* {"traces":..,"sample_rate":..} */
    char owner[72];     /* the API key name the request came with, "" = none */
    char remote[64];    /* the client's address, for the audit log */
    /* POST /runs from a preset: where its scenario's errors point, "/overrides" or
     * "/preset" (the fields the client sent); NULL: "/scenario". */
    const char *scenario_base;
    /* Results, written by the worker. */
    int http_status;
    char *body;
    /* Set by the service thread when the HTTP connection went away; the worker
     * then stops the run at its next slice. */
    atomic_int abandoned;
    struct lws *wsi;
} tvsim__serve_job;

typedef struct tvsim__serve_pool tvsim__serve_pool;

/* workers 0: no threads; the caller ticks with tvsim__serve_pool_service_due (the
 * fuzz harnesses, tests/fuzz). */
int tvsim__serve_pool_start(struct tvsim__serve_server *srv, int workers, tvsim__serve_pool **out);
/* Stops claiming, finishes in-flight runs, joins the workers. */
void tvsim__serve_pool_stop(tvsim__serve_pool *p);
void tvsim__serve_pool_free(tvsim__serve_pool *p);
/* Schedules a session (due now). */
void tvsim__serve_pool_add(tvsim__serve_pool *p, tvsim__serve_session *s);
/* Makes the session due now (after a command or a consumed frame). */
void tvsim__serve_pool_wake(tvsim__serve_pool *p, tvsim__serve_session *s);
/* Unschedules; returns 1 if the session can be freed now, 0 if a worker holds it
 * (it will appear in the retired mailbox). */
int tvsim__serve_pool_detach(tvsim__serve_pool *p, tvsim__serve_session *s);
/* Queues a REST run; returns 0, or -1 when the queue is full. */
int tvsim__serve_pool_submit(tvsim__serve_pool *p, tvsim__serve_job *job);
/* New batch runs were stored: let workers claim them. */
void tvsim__serve_pool_batch_kick(tvsim__serve_pool *p);
int tvsim__serve_pool_busy_workers(tvsim__serve_pool *p);
int tvsim__serve_pool_queued_jobs(tvsim__serve_pool *p);
/* 1 once the pool is stopping (batch workers put unstarted claims back). */
int tvsim__serve_pool_stopping(tvsim__serve_pool *p);
/* Ticks every session that is due (workers call this between slices of a run). */
void tvsim__serve_pool_service_due(tvsim__serve_pool *p);

/* ------------------------------------------------------------------- runs */

typedef struct tvsim__serve_run_opts {
    int traces;      /* 0: KPIs only */
    char **channels; /* traces of these channels; NULL = all */
    size_t nchannels;
    double sample_rate_hz;     /* <= 0: scenario default */
    atomic_int *cancel;        /* NULL, or set to non-zero to stop the run at its next slice */
    const char *owner;         /* the API key charged for the run's CPU time, NULL or "" = none */
    void (*parsed)(void *ctx); /* NULL, or called once the scenario is parsed and checked */
    double *cpu_used_s;        /* NULL: charge owner in memory; else the run's CPU s go here */
    void *parsed_ctx;
} tvsim__serve_run_opts;

/* Server-side error codes of a run, beside the core's negative TVSIM_E* codes. */
#define TVSIM__SERVE_EBUDGET    (-100) /* a budget option was exceeded (err names it) */
#define TVSIM__SERVE_ECANCELLED (-101) /* the client went away or the server stops */

/* Parses {"traces":..,"channels":..,"sample_rate":..} (already validated). */
void tvsim__serve_run_opts_parse(const cJSON *o, tvsim__serve_run_opts *out);
void tvsim__serve_run_opts_free(tvsim__serve_run_opts *o);
/* Runs one scenario to its duration. On success *result is {"kpis":..,"traces":..}
 * (malloc'd) and 0 is returned; on failure err says why. pool may be NULL; when set,
 * due live sessions are ticked between slices so batch work never starves them. */
int tvsim__serve_run_scenario(struct tvsim__serve_server *srv, const char *json, size_t len,
                              const tvsim__serve_run_opts *o, char **result, tvsim_error *err);

/* ------------------------------------------------------------ connections */

typedef enum tvsim__serve_policy {
    TVSIM__POLICY_DROP = 0,      /* skip frames and report how many */
    TVSIM__POLICY_DISCONNECT = 1 /* cut the client off */
} tvsim__serve_policy;

/* How a subscription's frames are sent (docs/protocol.md, binary frames): the
 * value is the byte size of one binary value. */
typedef enum tvsim__serve_encoding {
    TVSIM__ENC_JSON = 0, /* text frames, JSON (the default) */
    TVSIM__ENC_F32 = 4,  /* binary frames, little-endian float32 rows */
    TVSIM__ENC_F64 = 8   /* binary frames, little-endian float64 rows */
} tvsim__serve_encoding;

typedef struct tvsim__serve_sub {
    struct tvsim__serve_session *s;
    struct tvsim__serve_conn *c;
    struct tvsim__serve_sub *next_in_conn, *next_in_session;
    int *idx;
    size_t n;
    double rate_hz;
    int64_t period_ns;
    int64_t next_send_ns;
    int decimate;
    tvsim__serve_policy policy;
    tvsim__serve_encoding encoding;
    uint64_t cursor;  /* next chunk seq to send */
    uint64_t dropped; /* frames skipped since the last frame sent */
    uint64_t frames;
    struct tvsim__serve_sub *ready_next; /* in the connection's ready FIFO */
    int ready;
    /* The session's messages to this connection waiting for frames (after_seq),
     * and any after them, in order. */
    tvsim__serve_msg *held_head, *held_tail;
} tvsim__serve_sub;

typedef struct tvsim__serve_conn {
    struct lws *wsi;
    struct tvsim__serve_server *srv;
    uint64_t serial;
    struct tvsim__serve_conn *next, *prev;
    tvsim__serve_buf rx;
    tvsim__serve_msg *out_head, *out_tail;
    int nout;
    tvsim__serve_sub *subs;
    tvsim__serve_sub *ready_head, *ready_tail; /* subscriptions with data to send */
    int nready;
    int owned;
    double tokens;
    int64_t tokens_ns;
    int close_code;
    char close_reason[100];
    int timer_armed;
    tvsim__serve_who who;   /* set by the handshake's Authorization or by hello */
    int authed;             /* 0 until then: only hello is accepted */
    int flush_before_close; /* write the queued replies before the close frame */
    char remote[64];        /* the peer's address */
} tvsim__serve_conn;

/* ----------------------------------------------------------------- server */

typedef struct tvsim__serve_server {
    tvsim_serve_options opt;
    struct lws_context *ctx;
    struct lws_vhost *vhost;
    struct lws_protocols protocols[3]; /* must outlive the context */
    int port;                          /* the port actually bound */
    atomic_int stop;                   /* set by the signal thread */
    int stopping;                      /* service thread: shutdown in progress */
    tvsim__serve_pool *pool;
    tvsim_serve_store *store;
    tvsim__serve_metrics metrics;
    char web_root[PATH_MAX]; /* realpath of the web directory, "" when absent */
    double started_wall_s;

    /* Service thread only. */
    tvsim__serve_session **buckets;
    size_t nbuckets, nsessions;
    tvsim__serve_scn scn[TVSIM__SCN_CACHE]; /* text NULL: a free slot */
    uint64_t scn_clock;
    tvsim__serve_conn *conns;
    size_t nconns;
    uint64_t next_serial;
    lws_sorted_usec_list_t sul_housekeep;

    /* Mailbox from the workers (mail_mu). */
    pthread_mutex_t mail_mu;
    tvsim__serve_session **dirty;
    size_t ndirty, dirty_cap;
    tvsim__serve_session *retired; /* linked via hash_next */
    tvsim__serve_job *done_jobs;
    int mail_signalled;
    int64_t mail_quiet_until_ns; /* after a drain, wake-ups wait for sul_mail instead */
    lws_sorted_usec_list_t sul_mail;
    atomic_long batch_queued;           /* runs waiting in the store (approximate, for 429) */
    struct tvsim__serve_agent *agent;   /* heartbeats and wake-ups (serve_worker.c) */
    struct tvsim__serve_report *report; /* the validation report (serve_report.c), lazily */
    void *audit;                        /* FILE * of --audit-log, NULL = stderr */
    /* CPU seconds of runs per key and minute, the last hour (usage_mu). */
    pthread_mutex_t usage_mu;
    struct tvsim__serve_usage *usage;
    size_t nusage;
    /* The active API keys as the agent last read them (mail_mu), for the service
     * thread to close the WebSockets of revoked keys (tvsim__serve_conn_recheck_keys). */
    struct tvsim__serve_active_key *active_keys;
    size_t nactive_keys;
    int active_keys_fresh;
    /* The in-process HTTP request being answered (tvsim__serve_http_request, the
     * fuzz harnesses) and its state, NULL otherwise. Service thread only. */
    const struct tvsim__serve_http_in *http_in;
    void *http_in_state;
} tvsim__serve_server;

typedef struct tvsim__serve_active_key {
    char name[72];
    double created_s;
} tvsim__serve_active_key;

/* serve_auth.c: access control (docs/security.md). */
/* Checks the options at start: a non-loopback --host needs a key or --auth none.
 * Opens the audit log. 0 to go on, else the exit status (message printed). */
int tvsim__serve_auth_start(tvsim__serve_server *srv);
void tvsim__serve_auth_stop(tvsim__serve_server *srv);
/* 1 when access control is on now, 0 when off, < 0 when the store cannot say. */
int tvsim__serve_auth_on(tvsim__serve_server *srv);
/* Checks a presented key (NULL: none): 0 with who filled, 401 (no key, or not a
 * valid one: why says which), 503 when the store cannot be asked. */
int tvsim__serve_auth_key(tvsim__serve_server *srv, const char *key, tvsim__serve_who *who,
                          char *why, size_t why_cap);
/* The same for a request's Authorization: Bearer header. */
int tvsim__serve_auth_request(tvsim__serve_server *srv, struct lws *wsi, tvsim__serve_who *who,
                              char *why, size_t why_cap);
/* The same for an Authorization header's value (NULL: none), as an in-process
 * request (tvsim__serve_http_request) carries it. */
int tvsim__serve_auth_header(tvsim__serve_server *srv, const char *value, tvsim__serve_who *who,
                             char *why, size_t why_cap);
/* 1 when who may see what owner (a key name, "" none) owns: its own, or any for
 * admin, or anything while access control is off. */
int tvsim__serve_auth_owns(const tvsim__serve_who *who, const char *owner);
/* The peer's numeric address. */
void tvsim__serve_peer(struct lws *wsi, char *out, size_t cap);
/* Charges cpu_s seconds to key (any thread). */
void tvsim__serve_usage_add(tvsim__serve_server *srv, const char *key, double cpu_s);
/* CPU seconds charged to key over the last hour. */
double tvsim__serve_usage_hour(tvsim__serve_server *srv, const char *key);
/* 1 when the key named owner ("" = none) used up --key-cpu-per-hour: its REST runs
 * in this process and its batch runs in the store, over the last hour (msg says
 * so); else 0. Reads the store: workers only. */
int tvsim__serve_cpu_quota(tvsim__serve_server *srv, const char *owner, char *msg, size_t cap);
/* One audit line (serve_auth.h). */
void tvsim__serve_audit(tvsim__serve_server *srv, const char *key, const char *remote,
                        const char *action, const char *object, const char *result);

/* serve_main.c */
/* Every option's default (`tvsim serve --help`). */
void tvsim__serve_default_options(tvsim_serve_options *o);
/* The run budgets' defaults (docs/security.md), for `tvsim serve` and `tvsim worker`. */
void tvsim__serve_budget_defaults(tvsim_serve_options *o);
void tvsim__serve_notify(tvsim__serve_server *srv); /* lws_cancel_service, coalesced */
void tvsim__serve_mark_dirty(tvsim__serve_server *srv, tvsim__serve_session *s);
void tvsim__serve_job_done(tvsim__serve_server *srv, tvsim__serve_job *job);
void tvsim__serve_retire(tvsim__serve_server *srv, tvsim__serve_session *s);

/* The WebSocket protocol tvsim.v1, service thread only (docs/protocol.md). */

/* serve_registry.c: the live sessions by id, and their closing. */
tvsim__serve_session *tvsim__serve_registry_find(tvsim__serve_server *srv, const char *id);
void tvsim__serve_registry_add(tvsim__serve_server *srv, tvsim__serve_session *s);
void tvsim__serve_registry_remove(tvsim__serve_server *srv, tvsim__serve_session *s);
/* Drops s from the workers' mailbox (it is about to be freed). */
void tvsim__serve_mailbox_forget(tvsim__serve_server *srv, tvsim__serve_session *s);
/* Closes the orphans whose grace period is over. */
void tvsim__serve_ws_housekeep(tvsim__serve_server *srv);
/* Shutdown, after the workers are joined: frees every session. */
void tvsim__serve_ws_free_all(tvsim__serve_server *srv);

/* The request context: where replies go and what they echo. */
typedef struct tvsim__serve_req {
    tvsim__serve_conn *c;
    char id[400]; /* JSON text of the request id (64 characters, escaped), "" when absent */
    const char *type;
} tvsim__serve_req;

/* Removes a session: tells its watchers, unschedules it, frees it (now or once the
 * worker holding it lets go). requester (may be NULL) gets the reply with its
 * request id. */
void tvsim__serve_session_close(tvsim__serve_server *srv, tvsim__serve_session *s,
                                const tvsim__serve_req *requester, const char *reason,
                                const char *message);

/* serve_conn.c: connection lifetime and the write queue. */
int tvsim__serve_ws_callback(struct lws *wsi, enum lws_callback_reasons reason, void *user,
                             void *in, size_t len);
void tvsim__serve_ws_close_all(tvsim__serve_server *srv, int code, const char *reason);
/* A new connection's state, in srv's list (ESTABLISHED; the fuzz harnesses pass a
 * NULL wsi: replies then stay in out_head for the caller to take). */
tvsim__serve_conn *tvsim__serve_conn_open(tvsim__serve_server *srv, struct lws *wsi);
/* The connection went away: orphans the sessions it owns, frees c. */
void tvsim__serve_conn_closed(tvsim__serve_server *srv, tvsim__serve_conn *c);
/* Asks for a writeable callback (nothing for a connection without a wsi). */
void tvsim__serve_conn_wake(tvsim__serve_conn *c);
/* Closes the connection with code and reason once what is queued is written. */
void tvsim__serve_conn_kill(tvsim__serve_conn *c, int code, const char *reason);
/* Queues a message (takes it; NULL is ignored); a connection past its queue limit
 * is cut off. */
void tvsim__serve_conn_queue(tvsim__serve_conn *c, tvsim__serve_msg *m);
/* Queues the buffer's JSON and frees the buffer. */
void tvsim__serve_conn_send_buf(tvsim__serve_conn *c, tvsim__serve_buf *b);
/* Sends an error (no request id), then closes with 1008 (policy violation). */
void tvsim__serve_conn_refuse(tvsim__serve_conn *c, const char *code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
/* serve_wsmask.c: follows the frame headers of a WebSocket's socket (on: from the
 * handshake on; off: stop, before the socket closes); 1 once a client frame came
 * without the mask bit (RFC 6455 §5.1). */
void tvsim__serve_wsmask_track(int fd, int on);
int tvsim__serve_wsmask_unmasked(int fd);
/* Closes with 1002 every WebSocket that sent an unmasked frame (housekeeping). */
void tvsim__serve_conn_check_masks(tvsim__serve_server *srv);
/* Closes (1008, "key revoked") every WebSocket whose key is not among the active
 * ones (n of them): revoked in the store, perhaps by another process. */
void tvsim__serve_conn_recheck_keys(tvsim__serve_server *srv, const tvsim__serve_active_key *keys,
                                    size_t n);
/* Cuts c off when its key has --key-max-conns other connections already. */
void tvsim__serve_conn_key_limit(tvsim__serve_conn *c);
/* The connection with this serial (s's owner and watchers first), or NULL. */
tvsim__serve_conn *tvsim__serve_conn_by_serial(tvsim__serve_server *srv, tvsim__serve_session *s,
                                               uint64_t serial);

/* serve_requests.c: the message handlers. */
void tvsim__serve_ws_handle_message(tvsim__serve_conn *c, const char *data, size_t len);
/* An "error" reply to r, with the session id when not NULL. */
void tvsim__serve_reply_error(const tvsim__serve_req *r, const char *session, const char *code,
                              const char *path, const char *fmt, ...)
    __attribute__((format(printf, 5, 6)));

/* serve_frames.c: subscriptions, frames, and the workers' mailbox. */
void tvsim__serve_ws_drain_mailbox(tvsim__serve_server *srv);
/* The connection's subscription to s, made when it has none; NULL when out of memory. */
tvsim__serve_sub *tvsim__serve_sub_attach(tvsim__serve_conn *c, tvsim__serve_session *s);
tvsim__serve_sub *tvsim__serve_sub_find(tvsim__serve_conn *c, tvsim__serve_session *s);
void tvsim__serve_sub_free(tvsim__serve_sub *u); /* queues its held messages to its connection */
/* Queues u's held messages whose frames have been sent (all of them with
 * TVSIM__HELD_ALL), or frees them all (TVSIM__HELD_FREE: the connection is gone). */
enum { TVSIM__HELD_DUE, TVSIM__HELD_ALL, TVSIM__HELD_FREE };
void tvsim__serve_sub_release_held(tvsim__serve_sub *u, int how);
/* The session ticks as fast as its fastest subscriber reads (call after a change). */
void tvsim__serve_sub_changed(tvsim__serve_session *s);
/* The connection's FIFO of subscriptions with frames to send. */
void tvsim__serve_sub_ready(tvsim__serve_sub *u);
tvsim__serve_sub *tvsim__serve_sub_pop_ready(tvsim__serve_conn *c);

enum {
    TVSIM__FRAME_NONE = 0,  /* nothing to send */
    TVSIM__FRAME_READY = 1, /* a frame is in the buffer */
    TVSIM__FRAME_LATER = 2, /* rate-gated: try again in *wait_ns */
    TVSIM__FRAME_CUT = 3    /* a "disconnect" subscriber fell behind the ring */
};

/* Builds the next frame for u into b, if one is due. */
int tvsim__serve_frame_build(tvsim__serve_sub *u, tvsim__serve_buf *b, int64_t now,
                             int64_t *wait_ns);

/* serve_rest.c (also dispatches static files) */
int tvsim__serve_http_callback(struct lws *wsi, enum lws_callback_reasons reason, void *user,
                               void *in, size_t len);
size_t tvsim__serve_http_pss_size(void);
/* An HTTP request without a socket: its header values by lws token (NULL =
 * absent; the method is the one whose WSI_TOKEN_*_URI is set, the query is
 * WSI_TOKEN_HTTP_URI_ARGS "a=1&b=2"). It carries no API key. */
typedef struct tvsim__serve_http_in {
    const char *hdr[WSI_TOKEN_COUNT];
} tvsim__serve_http_in;
typedef struct tvsim__serve_http_out {
    int status;        /* 0: nothing would be sent */
    const char *ctype; /* static */
    char *body;        /* malloc'd (the caller frees), NULL = empty */
    size_t body_len;
    char location[128], allow[64];
} tvsim__serve_http_out;
/* Answers one request as the lws callback does (the same routing, checks and
 * handlers; serve_rest.c), for the fuzz harnesses: path without the query, body
 * of len bytes. A POST /runs or /batches waits for its job (the pool needs a
 * worker). 0, or -1 when out of memory. */
int tvsim__serve_http_request(tvsim__serve_server *srv, const tvsim__serve_http_in *in,
                              const char *path, const char *body, size_t len,
                              tvsim__serve_http_out *out);
void tvsim__serve_rest_job_delivered(tvsim__serve_server *srv, tvsim__serve_job *job);
/* POST /batches on a worker: fills job's status, body and location. */
void tvsim__serve_rest_batch_job(tvsim__serve_server *srv, tvsim__serve_job *job);
/* POST /validate on a worker: fills job's status and body. */
void tvsim__serve_rest_validate_job(tvsim__serve_server *srv, tvsim__serve_job *job);
/* POST /runs on a worker, before the run: 0 when job now holds the scenario to run
 * and its options, 1 when refused (job's status and body filled). */
int tvsim__serve_rest_run_parse(tvsim__serve_server *srv, tvsim__serve_job *job);

/* Cross-site checks (serve_rest.c): the Host header names this server (DNS
 * rebinding), and a browser's Origin is the server's own or an allowed one. */
int tvsim__serve_host_allowed(const tvsim__serve_server *srv, struct lws *wsi);
int tvsim__serve_origin_allowed(const tvsim__serve_server *srv, struct lws *wsi);
/* Parses exactly one JSON value (whitespace around it only); NULL otherwise. */
cJSON *tvsim__serve_parse_one(const char *data, size_t len);

/* serve_static.c: resolves a URL path under the web root. Returns 200 with the file
 * path in out, 403 for a traversal attempt, 404 when missing. */
int tvsim__serve_static_resolve(const tvsim__serve_server *srv, const char *url_path, char *out,
                                size_t out_cap);
const char *tvsim__serve_static_mime(const char *path);
/* A compiled-in document for a URL path under /docs/ ("/docs/physics.md"): 200 with
 * its text (NUL-terminated) and length, 404 for any other name under /docs/, 0 when
 * the path is not under /docs/. */
int tvsim__serve_doc_lookup(const char *url_path, const unsigned char **text, size_t *len);

/* serve_metrics.c */
char *tvsim__serve_metrics_text(tvsim__serve_server *srv);
void tvsim__serve_metrics_sample_rtf(tvsim__serve_server *srv);

/* serve_batch.c */
/* Validates and expands a POST /batches body; on success stores the batch and fills
 * id. On failure returns the HTTP status and writes a JSON error body. */
int tvsim__serve_batch_submit(tvsim__serve_server *srv, const char *body, size_t len,
                              const char *owner, char *id_out, size_t id_cap, char **err_body);
/* A bundled scenario (scenarios_dir/NAME.json) or, failing that, a vehicle preset
 * document {"mode":"vehicle","vehicle":NAME}. NULL for a bad name or bad JSON. */
cJSON *tvsim__serve_load_preset(const tvsim__serve_server *srv, const char *name, char *why,
                                size_t why_cap);
/* The API documents docs/api/openapi.json and asyncapi.json, compiled in by
 * cmake/embed.cmake (NUL-terminated; _len excludes the NUL). */
extern const unsigned char tvsim__api_openapi[];
extern const size_t tvsim__api_openapi_len;
extern const unsigned char tvsim__api_asyncapi[];
extern const size_t tvsim__api_asyncapi_len;
/* Builds a JSON error body {"error":{"code","path","message"}}. */
char *tvsim__serve_error_body(const char *code, const char *path, const char *message);

/* The validation report (serve_report.c): what "status" (GET, or POST = start
 * it unless done or running) or "html" (the page) answers; *status the HTTP
 * status, *ctype the content type. Service thread; never waits for the
 * generation. tvsim__serve_report_stop() cancels and joins it (shutdown). */
char *tvsim__serve_report_request(tvsim__serve_server *srv, int post, const char *what, int *status,
                                  const char **ctype);
void tvsim__serve_report_stop(tvsim__serve_server *srv);

/* POST /api/v1/tyres/curves (serve_tyres.c): the response body for a request
 * body, JSON either way; *status gets the HTTP status. Bounded work. */
char *tvsim__serve_tyre_curves(tvsim__serve_server *srv, const char *body, size_t len, int *status);
/* Checks a run-options object ("traces","channels","sample_rate") at base path. */
int tvsim__serve_check_run_opts(const cJSON *o, const char *base, char *path, size_t path_cap,
                                char *msg, size_t msg_cap);
/* A claimed run's scenario text: the stored one, or for a sweep (whose options hold
 * the base once and whose run holds only its pointer: value pairs) the base with
 * the pairs set. malloc'd; NULL when out of memory. */
char *tvsim__serve_batch_scenario(const cJSON *options, const char *stored);

/* A sweep's runs: each run's scenario (or its varied pairs, as the store keeps
 * them) and its varied pairs as JSON (serve_batch.c). */
typedef struct tvsim__expansion {
    char **scenarios;
    char **params;
    size_t n, cap;
} tvsim__expansion;

void tvsim__serve_expansion_free(tvsim__expansion *e);
int tvsim__serve_sweep_expand(const cJSON *sweep, size_t max, int keep_scenarios,
                              tvsim__serve_pool *pool, tvsim__expansion *ex, const cJSON **base_out,
                              char **err_body);

/* A batch's results, one row per run, as GET /api/v1/batches/{id}/results
 * gives them (serve_rest.c): the JSON array of rows, or the CSV. */
typedef struct tvsim__row {
    long idx;
    char state[12];
    char *params, *result, *error;
} tvsim__row;

typedef struct tvsim__rows {
    tvsim__row *v;
    size_t n, cap;
    int oom;
} tvsim__rows;

void tvsim__serve_rows_free(tvsim__rows *r);
void tvsim__serve_results_rows_json(tvsim__serve_buf *b, const tvsim__rows *rows);
char *tvsim__serve_results_csv(const tvsim__rows *rows);
/* Worker side: claims and runs one stored batch run. Returns 1 if one ran. */
int tvsim__serve_batch_work_one(tvsim__serve_server *srv);

/* serve_worker.c: the store agent thread (heartbeats that keep this process's
 * leases, LISTEN/NOTIFY wake-ups of the batch workers, a cached view of the store
 * for /api/v1/health and /metrics), and `tvsim worker`. */
typedef struct tvsim__serve_agent tvsim__serve_agent;
int tvsim__serve_agent_start(tvsim__serve_server *srv);
void tvsim__serve_agent_stop(tvsim__serve_server *srv);
/* Appends ,"store":{...},"worker_processes":[...] to the health JSON. srv's
 * store must be open (it is before any request is answered); its agent may be
 * NULL (no agent thread: only the store's own fields then). */
void tvsim__serve_agent_health(tvsim__serve_server *srv, tvsim__serve_buf *b);
/* Appends the store and worker series to the metrics text. */
void tvsim__serve_agent_metrics(tvsim__serve_server *srv, tvsim__serve_buf *b);
/* 1 while the last look at the store found it reachable. */
int tvsim__serve_agent_store_up(tvsim__serve_server *srv);
int tvsim_worker_main(int argc, char **argv);

#endif /* TVSIM_SERVE_INTERNAL_H */
