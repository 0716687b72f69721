/* No global state: two sessions stepped on two threads at once give exactly
 * the samples each gives alone. */
#include <pthread.h>

#include "testutil.h"

typedef struct job {
    const char *file;
    tu_run run;
} job;

static void *worker(void *arg)
{
    job *j = arg;
    j->run = tu_run_file(j->file);
    return NULL;
}

/* Sessions of one parsed scenario, made, run and freed on several threads at
 * once: they share the scenario's copy (tvsim__scenario_share), made by the
 * first of them, and the last to go frees it. */
typedef struct shared_job {
    const tvsim_scenario *sc;
    tu_run run;
} shared_job;

static void *shared_worker(void *arg)
{
    shared_job *j = arg;
    tvsim_error err = {0};
    if (tvsim_session_create(j->sc, &j->run.session, &err) != TVSIM_OK) {
        fprintf(stderr, "session: %s\n", err.message);
        exit(2);
    }
    tu_run_session(&j->run, tvsim_scenario_duration(j->sc));
    return NULL;
}

static void *free_worker(void *arg)
{
    tu_free(arg);
    return NULL;
}

static int same(const tu_run *a, const tu_run *b)
{
    return a->n == b->n && a->width == b->width &&
           memcmp(a->data, b->data, sizeof(double) * a->n * a->width) == 0;
}

int main(void)
{
    const char *files[2] = {"scenarios/ntu_vehicle_brake.json",
                            "scenarios/chen_ntu_friction_tb20.json"};
    job alone[2], both[2];
    for (int i = 0; i < 2; i++) {
        alone[i].file = files[i];
        worker(&alone[i]);
    }
    for (int round = 0; round < 3; round++) {
        pthread_t th[2];
        for (int i = 0; i < 2; i++) {
            both[i].file = files[i % 2];
            pthread_create(&th[i], NULL, worker, &both[i]);
        }
        for (int i = 0; i < 2; i++)
            pthread_join(th[i], NULL);
        for (int i = 0; i < 2; i++) {
            CHECK(same(&both[i].run, &alone[i].run), "round %d: %s on a thread = alone", round,
                  files[i]);
            tu_free(&both[i].run);
        }
    }
    /* The same scenario on both threads at once. */
    pthread_t th[2];
    for (int i = 0; i < 2; i++) {
        both[i].file = files[0];
        pthread_create(&th[i], NULL, worker, &both[i]);
    }
    for (int i = 0; i < 2; i++)
        pthread_join(th[i], NULL);
    CHECK(same(&both[0].run, &alone[0].run) && same(&both[1].run, &alone[0].run),
          "one scenario twice at once");
    /* One parsed scenario, its sessions made and freed on two threads at once. */
    for (int round = 0; round < 3; round++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", TVSIM_SOURCE_DIR, files[1]);
        size_t len = 0;
        char *text = tu_read_file(path, &len);
        tvsim_scenario *sc = NULL;
        tvsim_error err = {0};
        if (!text || tvsim_scenario_parse(text, len, &sc, &err) != TVSIM_OK) {
            fprintf(stderr, "%s: %s\n", path, err.message);
            return 2;
        }
        free(text);
        shared_job sj[2] = {{sc, {0}}, {sc, {0}}};
        for (int i = 0; i < 2; i++)
            pthread_create(&th[i], NULL, shared_worker, &sj[i]);
        for (int i = 0; i < 2; i++)
            pthread_join(th[i], NULL);
        CHECK(same(&sj[0].run, &alone[1].run) && same(&sj[1].run, &alone[1].run),
              "round %d: two threads' sessions of one parsed scenario = alone", round);
        if (round == 1) tvsim_scenario_free(sc); /* before its sessions go */
        for (int i = 0; i < 2; i++)
            pthread_create(&th[i], NULL, free_worker, &sj[i].run);
        for (int i = 0; i < 2; i++)
            pthread_join(th[i], NULL);
        if (round != 1) tvsim_scenario_free(sc);
    }
    for (int i = 0; i < 2; i++) {
        tu_free(&both[i].run);
        tu_free(&alone[i].run);
    }
    return tu_finish();
}
