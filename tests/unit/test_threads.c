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
    for (int i = 0; i < 2; i++) {
        tu_free(&both[i].run);
        tu_free(&alone[i].run);
    }
    return tu_finish();
}
