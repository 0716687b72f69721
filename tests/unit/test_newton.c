/* The Newton matrix's linear algebra (core/src/newton.c, docs/scenario.md "Newton matrix"):
 * - the block-triangular factorisation solves (I - gamma J) x = b like a dense
 *   LU, on random matrices with planted peelable states (every size, density,
 *   gamma, aliasing x == b), peels exactly the planted states, and reports a
 *   zero pivot; its core substitution, unrolled per core size, gives the bits
 *   of plain loops;
 * - as a SUNLinearSolver on a dense M it agrees with SUNDIALS' dense solver;
 * - only passive states (Jacobian columns skipped: the energies, the position
 *   and heading, links model.c finds unread) read passive states, at states
 *   along every bundled scenario's run, and the wheels and motors are read;
 * - every bundled scenario run with newton.c's Jacobian and solver gives the
 *   trajectory of CVODE's own difference quotients and dense LU, every state
 *   within 1e-6 of its range at tight tolerances, where round-off of the linear
 *   solve cannot move a run onto another path. */
#include <dirent.h>

#include <sunlinsol/sunlinsol_dense.h>

#include "newton.h"
#include "session.h"
#include "testutil.h"

static unsigned long long rng_state = 0x9e3779b97f4a7c15ull;

static double uniform(void) /* [0, 1), xorshift64* */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 0x2545f4914f6cdd1dull) >> 11) / 9007199254740992.0;
}

/* Reference: Gaussian elimination with partial pivoting on a copy of M. */
static int dense_solve(const double *m_colmajor, int n, const double *b, double *x)
{
    double a[64 * 65];
    for (int i = 0; i < n; i++) {
        for (int k = 0; k < n; k++)
            a[i * (n + 1) + k] = m_colmajor[k * n + i];
        a[i * (n + 1) + n] = b[i];
    }
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(a[i * (n + 1) + k]) > fabs(a[p * (n + 1) + k])) p = i;
        if (a[p * (n + 1) + k] == 0.0) return -1;
        for (int c = 0; c <= n; c++) {
            double t = a[k * (n + 1) + c];
            a[k * (n + 1) + c] = a[p * (n + 1) + c];
            a[p * (n + 1) + c] = t;
        }
        for (int i = k + 1; i < n; i++) {
            double l = a[i * (n + 1) + k] / a[k * (n + 1) + k];
            for (int c = k; c <= n; c++)
                a[i * (n + 1) + c] -= l * a[k * (n + 1) + c];
        }
    }
    for (int i = n - 1; i >= 0; i--) {
        double acc = a[i * (n + 1) + n];
        for (int c = i + 1; c < n; c++)
            acc -= a[i * (n + 1) + c] * x[c];
        x[i] = acc / a[i * (n + 1) + i];
    }
    return 0;
}

/* A random J (column-major) whose last n_leaf variables of a random order
 * are peelable: a leaf's column is zero in every core row and in the rows of
 * leaves planted before it. Returns the planted core size. */
static int planted_jacobian(int n, int n_leaf, double density, double *j)
{
    int order[64];
    for (int i = 0; i < n; i++)
        order[i] = i;
    for (int i = n - 1; i > 0; i--) {
        int k = (int)(uniform() * (i + 1));
        int t = order[i];
        order[i] = order[k];
        order[k] = t;
    }
    int rank[64]; /* position in the order: core < n - n_leaf <= leaves */
    for (int i = 0; i < n; i++)
        rank[order[i]] = i;
    int n_core = n - n_leaf;
    for (int col = 0; col < n; col++)
        for (int row = 0; row < n; row++) {
            double v = uniform() < density ? 4.0 * uniform() - 2.0 : 0.0;
            if (row == col) v = 4.0 * uniform() - 2.0;
            /* Leaf col read only by itself and by leaves after it in the order. */
            if (rank[col] >= n_core && row != col && rank[row] <= rank[col]) v = 0.0;
            j[col * n + row] = v;
        }
    /* Keep every core variable coupled (a ring), so exactly n_leaf peel. */
    for (int a = 0; a < n_core && n_core > 1; a++) {
        int from = order[a], to = order[(a + 1) % n_core];
        if (j[from * n + to] == 0.0) j[from * n + to] = 0.5 + uniform();
    }
    return n_core;
}

static void test_block_lu_random(void)
{
    int trials = 0, peeled_right = 0, bad = 0, same_bits = 1;
    double worst = 0.0;
    for (int trial = 0; trial < 3000; trial++) {
        int n = 1 + (int)(uniform() * 40);
        int n_leaf = (int)(uniform() * (n + 1));
        double density = uniform();
        double gamma = trial % 7 == 0 ? 1.0 : 1e-4 + 0.2 * uniform();
        double j[64 * 64], m[64 * 64], b[64], x[64], ref[64];
        int n_core = planted_jacobian(n, n_leaf, density, j);
        for (int col = 0; col < n; col++)
            for (int row = 0; row < n; row++)
                m[col * n + row] = (row == col ? 1.0 : 0.0) - gamma * j[col * n + row];
        for (int i = 0; i < n; i++)
            b[i] = 2.0 * uniform() - 1.0;
        if (dense_solve(m, n, b, ref) != 0) continue;
        tvsim__block_lu f;
        if (tvsim__block_lu_init(&f, n) != 0) {
            CHECK(0, "block_lu_init(%d) failed", n);
            return;
        }
        tvsim__block_lu_analyze(&f, j);
        int rc = tvsim__block_lu_factor(&f, gamma);
        if (rc != 0) { /* only an exactly zero pivot may fail */
            tvsim__block_lu_release(&f);
            continue;
        }
        trials++;
        /* A ring keeps the core; 1-variable cores have no ring, so >= peel. */
        peeled_right += n_core > 1 ? f.n_core == n_core : f.n_core <= n_core;
        double scale = 0.0;
        for (int i = 0; i < n; i++)
            scale = fmax(scale, fabs(ref[i]));
        if (trial % 2) {
            tvsim__block_lu_solve(&f, b, x);
        } else { /* in place */
            memcpy(x, b, sizeof(double) * (size_t)n);
            tvsim__block_lu_solve(&f, x, x);
        }
        /* Backward error |M x - b| / (|M| |x| + |b|): what a stable solve bounds. */
        double mnorm = 0.0, res = 0.0, bnorm = 0.0;
        for (int i = 0; i < n; i++) {
            double acc = -b[i], row = 0.0;
            for (int k = 0; k < n; k++) {
                acc += m[k * n + i] * x[k];
                row += fabs(m[k * n + i]);
            }
            mnorm = fmax(mnorm, row);
            res = fmax(res, fabs(acc));
            bnorm = fmax(bnorm, fabs(b[i]));
        }
        /* The core's substitutions, unrolled for its size or not, give the
         * bits of the plain column loops on the factor's own LU. */
        {
            int nc = f.n_core;
            double z[64];
            for (int a = 0; a < nc; a++)
                z[a] = b[f.src[a]];
            for (int k = 0; k < nc - 1; k++)
                for (int i = k + 1; i < nc; i++)
                    z[i] -= f.luc[k * nc + i] * z[k];
            for (int k = nc - 1; k >= 0; k--) {
                z[k] *= f.inv_pivot[k];
                for (int i = 0; i < k; i++)
                    z[i] -= f.luc[k * nc + i] * z[k];
            }
            for (int a = 0; a < nc; a++)
                same_bits &= memcmp(&z[a], &x[f.core[a]], sizeof(double)) == 0;
        }
        double d = res / (mnorm * scale + bnorm);
        if (d > worst) worst = d;
        if (d > 1e-13) bad++;
        tvsim__block_lu_release(&f);
    }
    CHECK(trials > 2500, "random trials run: %d", trials);
    CHECK(peeled_right == trials, "planted core found in %d of %d", peeled_right, trials);
    CHECK(bad == 0, "%d solves with a backward error above 1e-13 (worst %.3g)", bad, worst);
    CHECK(same_bits, "a core's substitution differs from the plain loops' bits");
}

static void test_block_lu_structure(void)
{
    /* x0 <-> x1 coupled; x2 reads x0 (a heading); x3 reads x2 (a position);
     * x4 reads x1 and x3 (an energy). Core {0, 1}; solve order 2, 3, 4. */
    double j[25] = {0};
#define JS(r, c, v) j[(c)*5 + (r)] = (v)
    JS(0, 0, -1.0);
    JS(0, 1, 2.0);
    JS(1, 0, -3.0);
    JS(1, 1, -0.5);
    JS(2, 0, 1.0);
    JS(3, 2, 4.0);
    JS(4, 1, 1.5);
    JS(4, 3, -2.0);
    JS(4, 4, 0.25);
#undef JS
    tvsim__block_lu f;
    CHECK(tvsim__block_lu_init(&f, 5) == 0, "init");
    tvsim__block_lu_analyze(&f, j);
    CHECK(f.n_core == 2 && f.core[0] == 0 && f.core[1] == 1, "core {0, 1}: %d", f.n_core);
    CHECK(f.n_leaf == 3 && f.leaf[0] == 2 && f.leaf[1] == 3 && f.leaf[2] == 4,
          "solve order 2, 3, 4: %d %d %d", f.leaf[0], f.leaf[1], f.leaf[2]);
    CHECK(tvsim__block_lu_factor(&f, 0.1) == 0, "factor");
    double b[5] = {1, -2, 0.5, 3, -1}, x[5], m[25], ref[5];
    for (int c = 0; c < 5; c++)
        for (int r = 0; r < 5; r++)
            m[c * 5 + r] = (r == c) - 0.1 * j[c * 5 + r];
    dense_solve(m, 5, b, ref);
    tvsim__block_lu_solve(&f, b, x);
    for (int i = 0; i < 5; i++)
        CHECK_NEAR(x[i], ref[i], 1e-13, "structured solve");
    /* gamma J_44 = 1 makes the energy's pivot zero: reported, not divided by. */
    CHECK(tvsim__block_lu_factor(&f, 4.0) == 1 + 4, "zero leaf pivot reported");
    /* A singular core: M = I - J = [[1, 2], [0.5, 1]], each reading the other. */
    double js[4] = {0.0, -0.5, -2.0, 0.0}; /* column-major */
    tvsim__block_lu g;
    tvsim__block_lu_init(&g, 2);
    tvsim__block_lu_analyze(&g, js);
    CHECK(g.n_core == 2, "coupled pair stays core");
    CHECK(tvsim__block_lu_factor(&g, 1.0) > 0, "zero core pivot reported");
    tvsim__block_lu_release(&g);
    tvsim__block_lu_release(&f);
}

/* The SUNLinearSolver on a dense M (no linsys function) against SUNDIALS'. */
static void test_against_sundials_dense(void)
{
    SUNContext ctx;
    if (SUNContext_Create(NULL, &ctx) != 0) {
        CHECK(0, "SUNContext_Create");
        return;
    }
    int n = 23;
    N_Vector b = N_VNew_Serial(n, ctx), x1 = N_VNew_Serial(n, ctx), x2 = N_VNew_Serial(n, ctx);
    SUNMatrix a = SUNDenseMatrix(n, n, ctx), a2 = SUNDenseMatrix(n, n, ctx);
    SUNLinearSolver ours = tvsim__newton_solver(n, ctx);
    SUNLinearSolver theirs = SUNLinSol_Dense(b, a2, ctx);
    CHECK(ours && theirs, "solvers created");
    CHECK(SUNLinSolGetType(ours) == SUNLINEARSOLVER_DIRECT, "direct solver");
    CHECK(SUNLinSolInitialize(ours) == 0 && SUNLinSolInitialize(theirs) == 0, "initialised");
    /* No factorisation yet (or J's columns in its place): recoverable, not garbage. */
    CHECK(SUNLinSolSolve(ours, a, x1, b, 0.0) == SUNLS_PACKAGE_FAIL_REC, "solve before a setup");
    for (int trial = 0; trial < 50; trial++) {
        double j[23 * 23];
        planted_jacobian(n, trial % 12, 0.3, j);
        double gamma = 0.01 + 0.1 * uniform();
        double *ma = SUNDenseMatrix_Data(a), *mb = SUNDenseMatrix_Data(a2);
        for (int c = 0; c < n; c++)
            for (int r = 0; r < n; r++)
                ma[c * n + r] = mb[c * n + r] = (r == c) - gamma * j[c * n + r];
        double *bd = N_VGetArrayPointer(b);
        for (int i = 0; i < n; i++)
            bd[i] = 2.0 * uniform() - 1.0;
        CHECK(SUNLinSolSetup(ours, a) == 0, "our setup");
        CHECK(SUNLinSolSetup(theirs, a2) == 0, "dense setup");
        SUNLinSolSolve(ours, a, x1, b, 0.0);
        SUNLinSolSolve(theirs, a2, x2, b, 0.0);
        double worst = 0.0, *p1 = N_VGetArrayPointer(x1), *p2 = N_VGetArrayPointer(x2);
        for (int i = 0; i < n; i++)
            worst = fmax(worst, fabs(p1[i] - p2[i]) / (1.0 + fabs(p2[i])));
        CHECK(worst < 1e-10, "trial %d: differs from SUNDIALS dense by %.3g", trial, worst);
    }
    /* A singular M is a recoverable setup failure, like SUNDIALS' dense. */
    memset(SUNDenseMatrix_Data(a), 0, sizeof(double) * (size_t)(n * n));
    CHECK(SUNLinSolSetup(ours, a) == SUNLS_LUFACT_FAIL, "singular M: LUFACT_FAIL");
    CHECK(SUNLinSolLastFlag(ours) > 0, "last flag names the pivot");
    SUNLinSolFree(ours);
    SUNLinSolFree(theirs);
    SUNMatDestroy(a);
    SUNMatDestroy(a2);
    N_VDestroy(b);
    N_VDestroy(x1);
    N_VDestroy(x2);
    SUNContext_Free(&ctx);
}

static tvsim_scenario *load(const char *path)
{
    tvsim_scenario *sc = NULL;
    tvsim_error err;
    return tvsim_scenario_load(path, &sc, &err) == TVSIM_OK ? sc : NULL;
}

/* Every channel of a run to t_end, as tu_run_session keeps them. */
static tu_run run_to(tvsim_session *s, double t_end)
{
    tu_run r = {0};
    r.session = s;
    tu_run_session(&r, t_end);
    return r;
}

/* The channels that are states or integrals of them: positions, heading,
 * speeds, yaw rate, sideslip, wheel and link speeds, energies. */
static int state_channel(const char *name)
{
    static const char *const exact[] = {"x",
                                        "y",
                                        "psi",
                                        "vx",
                                        "vy",
                                        "yaw_rate",
                                        "beta",
                                        "energy",
                                        "energy_dissipated",
                                        "energy_battery"};
    for (size_t i = 0; i < sizeof exact / sizeof exact[0]; i++)
        if (strcmp(name, exact[i]) == 0) return 1;
    return strncmp(name, "omega", 5) == 0;
}

/* At (t, y), perturb state k by small and large steps either way (the large
 * ones reach a motor's power limit, a slip's other sign): 1 if the
 * derivative of a state that is not passive changes. */
static int read_at(tvsim_session *s, double t, const double *y, int k)
{
    int n = s->n_state;
    double y2[256], f1[256], f2[256];
    tvsim__eval ev;
    tvsim__model_eval(s, t, y, &ev, f1);
    static const double steps[] = {1e-3, -1e-3, 1.0, -1.0, 1e3, -1e3};
    for (size_t q = 0; q < sizeof steps / sizeof steps[0]; q++) {
        memcpy(y2, y, sizeof(double) * (size_t)n);
        y2[k] += steps[q] * (1.0 + fabs(y[k]));
        tvsim__model_eval(s, t, y2, &ev, f2);
        for (int i = 0; i < n; i++)
            if (!tvsim__newton_is_passive(s->ls, i) && f1[i] != f2[i]) return 1;
    }
    return 0;
}

/* The passive states' Jacobian columns are not computed (newton.c): no
 * equation but the passive states' own may read them, at any state a run
 * passes through; and the wheels' and motors' links are seen read, so that this
 * check would catch them marked passive. */
static void check_structure(const char *name, const tvsim_scenario *sc, double t_end)
{
    tvsim_session *s = NULL;
    tvsim_error err;
    if (tvsim_session_create(sc, &s, &err) != TVSIM_OK) {
        CHECK(0, "%s: session: %s", name, err.message);
        return;
    }
    int n = s->n_state, read[256] = {0}, bad[256] = {0}, points = 0;
    size_t width = tvsim_session_channel_count(s);
    double *chunk = malloc(sizeof(double) * width * TVSIM_SAMPLE_BUFFER);
    for (double t = 0.0;; t += 0.125 * t_end) {
        int rc = TVSIM_OK;
        while (rc == TVSIM_OK && (tvsim_session_time(s) < t || tvsim_session_pending(s))) {
            rc = tvsim_session_advance(s, t);
            tvsim_session_read(s, chunk, TVSIM_SAMPLE_BUFFER);
        }
        if (rc != TVSIM_OK) break;
        const double *y = N_VGetArrayPointer(s->y);
        double ts = tvsim_session_time(s);
        points++;
        for (int k = 0; k < n; k++) {
            int r = read_at(s, ts, y, k);
            read[k] |= r;
            bad[k] |= r && tvsim__newton_is_passive(s->ls, k);
        }
        if (t >= t_end) break;
    }
    CHECK(points == 9, "%s: %d states checked", name, points);
    /* The tyres read every wheel's speed, a motor its own link's: seen read,
     * so marked passive they would fail the check above. */
    const tvsim__driveline_def *def = &s->sc->driveline;
    int must[256] = {0};
    if (s->sc->mode == TVSIM__MODE_VEHICLE && s->sc->body == TVSIM__BODY_TWO_TRACK)
        for (int i = 0; i < 4; i++)
            must[s->i_omega + def->wheel_link[i]] = 1;
    for (int e = 0; e < def->n_elements; e++)
        if (def->elements[e].kind == TVSIM__ELEM_MOTOR)
            must[s->i_omega + def->elements[e].link_a] = 1;
    for (int k = 0; k < n; k++) {
        CHECK(!bad[k], "%s: an equation reads state %d, whose Jacobian column is skipped", name, k);
        CHECK(read[k] || !must[k], "%s: no equation was seen to read link %d", name, k);
    }
    free(chunk);
    tvsim_session_free(s);
}

/* Samples of a moving car: each one has moved (x, y) from the one before
 * while vx > 0.1 m/s; -1 or the first sample that has not (a row repeating
 * its predecessor's state: a sample just past a step's end read from a
 * polynomial CVODE no longer interpolates, session.c step_state). */
static long first_stale_sample(const tu_run *r)
{
    size_t cx = r->width, cy = r->width, cvx = r->width;
    for (size_t c = 0; c < r->width; c++) {
        const char *ch = tvsim_session_channel_name(r->session, c);
        if (!strcmp(ch, "x")) cx = c;
        if (!strcmp(ch, "y")) cy = c;
        if (!strcmp(ch, "vx")) cvx = c;
    }
    if (cx == r->width || cy == r->width || cvx == r->width) return -1;
    for (size_t i = 1; i < r->n; i++) {
        const double *row = &r->data[i * r->width], *before = row - r->width;
        if (row[cvx] > 0.1 && row[cx] == before[cx] && row[cy] == before[cy]) return (long)i;
    }
    return -1;
}

static void compare_scenario(const char *name, const char *path)
{
    tvsim_scenario *sc = load(path);
    if (!sc) {
        CHECK(0, "%s: not loadable", name);
        return;
    }
    double t_end = fmin(tvsim_scenario_duration(sc), 10.0); /* each run's first 10 s */
    /* Tight tolerances: at the scenarios' own, round-off in the linear solve
     * can flip a non-smooth decision (the TVD saturating) onto another path
     * that is as right as the first (docs/scenario.md "Newton matrix"). */
    sc->solver.rtol = 1e-9;
    sc->solver.atol = 1e-10;
    tvsim_session *a = NULL, *b = NULL;
    tvsim_error err;
    if (tvsim_session_create(sc, &a, &err) != TVSIM_OK ||
        tvsim_session_create(sc, &b, &err) != TVSIM_OK) {
        CHECK(0, "%s: session: %s", name, err.message);
        tvsim_session_free(a);
        tvsim_scenario_free(sc);
        return;
    }
    {
        int follows = tvsim__driver_reads_position(a);
        int x_y = a->sc->mode == TVSIM__MODE_VEHICLE && !follows;
        for (int k = 0; k < 3; k++)
            CHECK(tvsim__newton_is_passive(a->ls, a->i_work + k), "%s: energy %d not passive", name,
                  k);
        for (int k = 0; k < 3 && a->sc->mode == TVSIM__MODE_VEHICLE; k++)
            CHECK(tvsim__newton_is_passive(a->ls, a->i_body + k) == x_y, "%s: %s is %spassive (%s)",
                  name,
                  k == 2 ? "psi"
                  : k    ? "y"
                         : "x",
                  x_y ? "not " : "",
                  follows ? "a path follower reads x, y" : "no equation reads x, y");
    }
    check_structure(name, sc, t_end);
    /* b: CVODE's own difference quotients and SUNDIALS' dense LU. */
    SUNLinearSolver dense = SUNLinSol_Dense(b->y, b->jac, b->ctx);
    CHECK(dense && CVodeSetLinearSolver(b->cvode, dense, b->jac) == CV_SUCCESS,
          "%s: dense solver installed", name);
    tu_run ra = run_to(a, t_end), rb = run_to(b, t_end);
    CHECK(ra.status == rb.status, "%s: status %d vs %d", name, ra.status, rb.status);
    CHECK(ra.n == rb.n && ra.width == rb.width, "%s: %zu vs %zu samples", name, ra.n, rb.n);
    CHECK(first_stale_sample(&ra) < 0 && first_stale_sample(&rb) < 0,
          "%s: the moving car moves at every sample (not at sample %ld / %ld)", name,
          first_stale_sample(&ra), first_stale_sample(&rb));
    if (ra.n == rb.n && ra.width == rb.width && ra.n > 0) {
        int worst_c = 0;
        double worst = 0.0;
        for (size_t c = 0; c < ra.width; c++) {
            if (!state_channel(tvsim_session_channel_name(a, c))) continue;
            double lo = INFINITY, hi = -INFINITY, d = 0.0;
            for (size_t i = 0; i < ra.n; i++) {
                double va = ra.data[i * ra.width + c], vb = rb.data[i * rb.width + c];
                lo = fmin(lo, vb);
                hi = fmax(hi, vb);
                d = fmax(d, fabs(va - vb));
            }
            double rel = d / fmax(hi - lo, 1e-9);
            if (rel > worst) {
                worst = rel;
                worst_c = (int)c;
            }
        }
        CHECK(worst <= 1e-6, "%s: channel %s differs by %.3g of its range", name,
              tvsim_session_channel_name(a, (size_t)worst_c), worst);
    }
    tvsim_solver_stats sa;
    tvsim_session_stats(a, &sa);
    CHECK(sa.jac_evals > 0 && sa.rhs_evals > sa.steps, "%s: %ld Jacobians, %ld rhs", name,
          sa.jac_evals, sa.rhs_evals);
    /* The energies are always peeled off the factored core. */
    CHECK(tvsim__newton_core_size(a->ls) >= 0 && tvsim__newton_core_size(a->ls) <= a->n_state - 3,
          "%s: core %d of %d states", name, tvsim__newton_core_size(a->ls), a->n_state);
    tu_free(&ra);
    tu_free(&rb);
    SUNLinSolFree(dense);
    tvsim_scenario_free(sc);
}

static void test_bundled_scenarios(void)
{
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/scenarios", TVSIM_SOURCE_DIR);
    DIR *d = opendir(dir);
    if (!d) {
        CHECK(0, "cannot open %s", dir);
        return;
    }
    int count = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        size_t len = strlen(e->d_name);
        if (len < 6 || strcmp(e->d_name + len - 5, ".json") != 0) continue;
        char path[2048];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        compare_scenario(e->d_name, path);
        count++;
    }
    closedir(d);
    CHECK(count >= 20, "bundled scenarios compared: %d", count);
}

int main(void)
{
    test_block_lu_structure();
    test_block_lu_random();
    test_against_sundials_dense();
    test_bundled_scenarios();
    return tu_finish();
}
