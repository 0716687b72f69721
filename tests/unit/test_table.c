/* Time tables (core/src/table.c): the cursor lookup the right-hand side uses
 * (tvsim__table_eval_cursor, from a remembered interval) gives exactly the
 * plain binary-search lookup's value, at and between breakpoints, on steps
 * (two points at one time), before and after the table, on random times
 * moving forwards, backwards and jumping, from any starting cursor; and the
 * plain lookup keeps its documented values (right-continuous steps, held
 * outside the range). */
#include "internal.h"
#include "testutil.h"

static unsigned long long rng_state = 0x2545f4914f6cdd1dull;

static double uniform(void) /* [0, 1), xorshift64* */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 0x2545f4914f6cdd1dull) >> 11) / 9007199254740992.0;
}

/* Same value or both NaN; -0 and +0 count as equal. */
static int same(double a, double b)
{
    return a == b || (isnan(a) && isnan(b));
}

static void documented_values(void)
{
    double t[] = {0.0, 1.0, 1.0, 2.0}, v[] = {0.0, 10.0, 20.0, 40.0};
    tvsim__table tb = {4, t, v};
    size_t c = 0;
    CHECK_NEAR(tvsim__table_eval(&tb, -1.0), 0.0, 0, "held before the first point");
    CHECK_NEAR(tvsim__table_eval(&tb, 0.5), 5.0, 1e-15, "linear between points");
    CHECK_NEAR(tvsim__table_eval(&tb, 1.0), 20.0, 0, "a step is right-continuous");
    CHECK_NEAR(tvsim__table_eval(&tb, 1.5), 30.0, 1e-15, "after the step");
    CHECK_NEAR(tvsim__table_eval(&tb, 9.0), 40.0, 0, "held after the last point");
    CHECK_NEAR(tvsim__table_eval_cursor(&tb, 1.0, &c), 20.0, 0, "cursor: the step");
    CHECK_NEAR(tvsim__table_eval_cursor(&tb, 0.999, &c), 9.99, 1e-12, "cursor: backwards");
    tvsim__table empty = {0, NULL, NULL};
    CHECK(tvsim__table_eval_cursor(&empty, 1.0, &c) == 0.0, "empty table reads 0");
    double t1[] = {0.0}, v1[] = {7.0};
    tvsim__table one = {1, t1, v1};
    CHECK(tvsim__table_eval_cursor(&one, 3.0, &c) == 7.0, "one point is a constant");
}

/* A random non-decreasing table with some steps (repeated times). */
static size_t random_table(double *t, double *v, size_t max)
{
    size_t n = 2 + (size_t)(uniform() * (double)(max - 1));
    double now = 10.0 * uniform() - 5.0;
    for (size_t i = 0; i < n; i++) {
        if (i > 0 && uniform() > 0.2) now += uniform() < 0.1 ? 1e-9 : uniform();
        t[i] = now;
        v[i] = 200.0 * uniform() - 100.0;
    }
    return n;
}

static void cursor_equals_plain(void)
{
    double t[300], v[300];
    long n_eval = 0, n_same = 0;
    for (int trial = 0; trial < 400; trial++) {
        size_t n = random_table(t, v, trial % 4 ? 300 : 4);
        tvsim__table tb = {n, t, v};
        /* Any cursor, even a stale or wild one, is a valid start. */
        size_t cursor = trial % 3 == 0 ? (size_t)-1 : trial % 3 == 1 ? n + 7 : 0;
        double span = t[n - 1] - t[0] + 2.0, start = t[0] - 1.0;
        double times[2000];
        int m = 0;
        for (size_t i = 0; i < n; i++) { /* at every breakpoint and just either side */
            times[m++] = t[i];
            times[m++] = nextafter(t[i], -INFINITY);
            times[m++] = nextafter(t[i], INFINITY);
            if (i + 1 < n) times[m++] = 0.5 * (t[i] + t[i + 1]);
        }
        for (int k = 0; k < 600 && m < 2000; k++) {
            int mode = k % 3;
            double prev = m ? times[m - 1] : start;
            if (mode == 0) /* forwards in small steps, as the solver moves */
                times[m++] = prev + 0.01 * span * uniform();
            else if (mode == 1) /* backwards, as a rejected step retries */
                times[m++] = prev - 0.005 * span * uniform();
            else /* anywhere */
                times[m++] = start + span * uniform();
        }
        for (int k = 0; k < m; k++) {
            double want = tvsim__table_eval(&tb, times[k]);
            double got = tvsim__table_eval_cursor(&tb, times[k], &cursor);
            n_eval++;
            n_same += same(got, want);
            if (!same(got, want) && n_eval - n_same < 5)
                fprintf(stderr, "trial %d t %.17g: %.17g vs %.17g\n", trial, times[k], got, want);
        }
        /* The reverse order over the same times. */
        for (int k = m - 1; k >= 0; k--) {
            n_eval++;
            n_same += same(tvsim__table_eval_cursor(&tb, times[k], &cursor),
                           tvsim__table_eval(&tb, times[k]));
        }
    }
    CHECK(n_same == n_eval, "cursor lookup = plain lookup: %ld of %ld", n_same, n_eval);
    CHECK(n_eval > 500000, "lookups compared: %ld", n_eval);
}

int main(void)
{
    documented_values();
    cursor_equals_plain();
    return tu_finish();
}
