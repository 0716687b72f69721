/* Heap of a live core session: N sessions of the loadgen's scenario (toyota_new_ev,
 * 3600 s, a steer step at 1 s) made from one parsed scenario, each with a sample
 * ring of two server ticks (as `tvsim serve` sets it), advanced by a few seconds.
 * Prints glibc's heap in use (mallinfo2) per session after creation and after the
 * run, and the parsed scenario's own heap; bench/load/README.md has the figures.
 * Asserts nothing.
 *
 * usage: tvsim_memcore [--sessions N] [--seconds S] [--capacity SAMPLES] */
#define _GNU_SOURCE
#include <malloc.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tvsim/tvsim.h"

static const char scenario_json[] =
    "{\"mode\":\"vehicle\",\"vehicle\":\"toyota_new_ev\",\"duration\":3600,\"driver\":{"
    "\"initial_speed\":16.7,\"steer\":[[0,0],[1,0],[1.1,0.02]]}}";

static double heap_kib(void)
{
    struct mallinfo2 mi = mallinfo2();
    return (double)(mi.uordblks + mi.hblkhd) / 1024.0;
}

int main(int argc, char **argv)
{
    int n = 200;
    double seconds = 2.0;
    size_t capacity = 20;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--sessions"))
            n = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--seconds"))
            seconds = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--capacity"))
            capacity = (size_t)atol(argv[i + 1]);
    }
    if (n < 1) n = 1;
    tvsim_error err;
    double h0 = heap_kib();
    tvsim_scenario *sc = NULL;
    if (tvsim_scenario_parse(scenario_json, sizeof scenario_json - 1, &sc, &err) != TVSIM_OK) {
        fprintf(stderr, "memcore: %s\n", err.message);
        return 1;
    }
    double h1 = heap_kib();
    tvsim_session **s = calloc((size_t)n, sizeof *s);
    if (!s) return 1;
    for (int i = 0; i < n; i++) {
        if (tvsim_session_create(sc, &s[i], &err) != TVSIM_OK) {
            fprintf(stderr, "memcore: %s\n", err.message);
            return 1;
        }
        tvsim_session_set_sample_capacity(s[i], capacity);
    }
    double h2 = heap_kib();
    size_t nch = tvsim_session_channel_count(s[0]);
    double *buf = malloc(sizeof(double) * capacity * nch);
    if (!buf) return 1;
    for (int i = 0; i < n; i++) {
        /* Server-like: one 20 ms tick at a time, read after each. */
        for (double t = 0.02; t <= seconds + 1e-9; t += 0.02) {
            tvsim_session_advance(s[i], t);
            while (tvsim_session_read(s[i], buf, capacity) > 0) {
            }
        }
    }
    double h3 = heap_kib();
    printf("sessions=%d channels=%zu capacity=%zu scenario_kib=%.1f create_kib_per_session=%.1f "
           "run_kib_per_session=%.1f\n",
           n, nch, capacity, h1 - h0, (h2 - h1) / n, (h3 - h1) / n);
    for (int i = 0; i < n; i++)
        tvsim_session_free(s[i]);
    tvsim_scenario_free(sc);
    free(s);
    free(buf);
    return 0;
}
