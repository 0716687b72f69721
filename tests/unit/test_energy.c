/* Energy balance (physics.md §1 power check), for every mechanism in both
 * modes and every bundled scenario: the change in kinetic energy equals the
 * work of the driving sources minus everything dissipated (friction elements,
 * tyre slip, aero, rolling resistance). Ideal meshes do no work. */
#include <dirent.h>

#include "testutil.h"

static void check_balance(tu_run *r, const char *what, double tolerance)
{
    tvsim_energy e;
    tvsim_session_energy(r->session, &e);
    double scale = fabs(e.work) + fabs(e.dissipated) + fabs(e.kinetic0) + 1e-9;
    double err = (e.kinetic - e.kinetic0) - (e.work - e.dissipated);
    CHECK(r->status == TVSIM_OK, "%s: run failed: %s", what,
          tvsim_session_error(r->session) ? tvsim_session_error(r->session) : "");
    CHECK(fabs(err) <= tolerance * scale, "%s: dKE - (W - D) = %g J of %g J", what, err, scale);
    CHECK(e.dissipated >= -1e-9 * scale, "%s: dissipation is not negative (%g J)", what,
          e.dissipated);
}

static const char *const cases[][2] = {
    {"rig open", "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":1,"
                 "\"driveline\":{\"mechanism\":\"open\"},"
                 "\"rig\":{\"input_torque\":[[0,0],[0.5,100]],\"load_left\":5,\"load_right\":20}}"},
    {"rig locked", "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":1,"
                   "\"driveline\":{\"mechanism\":\"locked\"},"
                   "\"rig\":{\"input_torque\":50,\"load_left\":5,\"load_right\":20}}"},
    {"rig ntu friction", "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":"
                         "1,\"driveline\":{\"mechanism\":\"ntu\","
                         "\"params\":{\"brake_model\":\"friction\"}},\"rig\":{\"input_torque\":300,"
                         "\"load_left\":10,\"load_right\":10,\"initial_case_speed\":20},"
                         "\"actuators\":{\"tv_brake\":[[0,0],[0.2,0],[0.3,40],[0.6,40],[0.7,0]]}}"},
    {"rig custom open",
     "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":1,\"driveline\":{"
     "\"mechanism\":\"custom\","
     "\"links\":[{\"name\":\"case\",\"inertia\":0.5}],"
     "\"constraints\":[{\"type\":\"bevel\",\"left\":\"wheel_left\","
     "\"right\":\"wheel_right\",\"case\":\"case\"}],"
     "\"elements\":[{\"type\":\"friction\",\"name\":\"clutch_lsd\",\"a\":\"wheel_left\","
     "\"b\":\"wheel_right\",\"signal\":\"tv_brake\"}]},"
     "\"rig\":{\"input_torque\":80,\"load_left\":5,\"load_right\":30},"
     "\"actuators\":{\"tv_brake\":[[0,0],[0.3,0],[0.4,15]]}}"},
    {"vehicle open",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"toyota_new_ev\",\"duration\":4,"
     "\"driveline\":{\"mechanism\":\"open\"},"
     "\"driver\":{\"initial_speed\":15,\"steer\":[[0,0],[1,0.03]],\"throttle\":0.5}}"},
    {"vehicle locked",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"toyota_conventional\",\"duration\":4,"
     "\"driveline\":{\"mechanism\":\"locked\",\"axle\":\"front\"},"
     "\"driver\":{\"initial_speed\":15,\"steer\":[[0,0],[1,0.04]],\"drive_torque\":30}}"},
    {"vehicle ntu prescribed",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"toyota_new_ev\",\"duration\":4,"
     "\"driveline\":{\"mechanism\":\"ntu\",\"params\":{\"case_inertia\":0.1}},"
     "\"driver\":{\"initial_speed\":15,\"steer\":[[0,0],[1,0.02]],\"drive_torque\":8},"
     "\"actuators\":{\"tv_brake\":[[0,0],[2,0],[2.2,20]]}}"},
    {"vehicle ntu friction",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"toyota_new_ev\",\"duration\":4,"
     "\"driveline\":{\"mechanism\":\"ntu\",\"params\":{\"case_inertia\":0.1,"
     "\"brake_model\":\"friction\"}},"
     "\"driver\":{\"initial_speed\":15,\"steer\":[[0,0],[1,0.02]],\"drive_torque\":8},"
     "\"actuators\":{\"tv_brake\":[[0,0],[2,0],[2.2,20]]}}"},
    {"vehicle in-wheel",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"generic_sedan\",\"duration\":4,"
     "\"driveline\":{\"mechanism\":\"in_wheel\"},"
     "\"driver\":{\"initial_speed\":20,\"steer\":[[0,0],[1,0.02]],\"drive_torque\":300},"
     "\"actuators\":{\"k_fl\":[[0,0.5],[2,0.3]],\"k_rl\":0.35}}"},
    {"vehicle braking to lock",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"generic_sedan\",\"duration\":5,"
     "\"driver\":{\"initial_speed\":10,\"brake\":[[0,0],[0.5,0],[0.6,6000]]}}"},
    {"rig ayc",
     "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":1,"
     "\"driveline\":{\"mechanism\":\"ayc\"},\"rig\":{\"input_torque\":100,\"load_left\":10,"
     "\"load_right\":10,\"initial_case_speed\":20},"
     "\"actuators\":{\"clutch_1\":[[0,0],[0.2,0],[0.3,40]],\"clutch_2\":[[0,0],[0.6,0],[0.7,30]]}"
     "}"},
    {"rig magna",
     "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":1,"
     "\"driveline\":{\"mechanism\":\"magna\"},\"rig\":{\"input_torque\":100,\"load_left\":10,"
     "\"load_right\":10,\"initial_case_speed\":20},"
     "\"actuators\":{\"clutch_right\":[[0,0],[0.2,0],[0.3,40]]}}"},
    {"rig zf",
     "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":1,"
     "\"driveline\":{\"mechanism\":\"zf\"},\"rig\":{\"input_torque\":100,\"load_left\":10,"
     "\"load_right\":10,\"initial_case_speed\":20},"
     "\"actuators\":{\"brake_left\":[[0,0],[0.2,0],[0.3,5]]}}"},
    {"rig superposition",
     "{\"mode\":\"rig\",\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"duration\":1,"
     "\"driveline\":{\"mechanism\":\"superposition\"},\"rig\":{\"input_torque\":100,"
     "\"load_left\":10,\"load_right\":10,\"initial_case_speed\":20},"
     "\"actuators\":{\"control_motor\":[[0,0],[0.2,0],[0.3,5]]}}"},
    {"vehicle elsd",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"generic_sedan\",\"duration\":4,"
     "\"driveline\":{\"mechanism\":\"elsd\"},\"road\":{\"mu\":[1,1,0.3,1]},"
     "\"driver\":{\"initial_speed\":10,\"throttle\":0.8},"
     "\"actuators\":{\"lsd_clutch\":[[0,0],[2,0],[2.1,200]]}}"},
    {"vehicle awd ayc",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"awd_1700\",\"duration\":4,"
     "\"road\":{\"mu\":0.35},\"driveline\":{\"front\":{\"mechanism\":\"open\"},"
     "\"rear\":{\"mechanism\":\"ayc\"},\"centre\":{\"type\":\"differential\"}},"
     "\"driver\":{\"initial_speed\":7,\"steer\":[[0,0],[1,0.1]],\"drive_torque\":30},"
     "\"actuators\":{\"rear_clutch_1\":[[0,0],[2,0],[2.2,300]]}}"},
    {"vehicle coupling zf",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"awd_1700\",\"duration\":4,"
     "\"driveline\":{\"front\":{\"mechanism\":\"open\"},\"rear\":{\"mechanism\":\"zf\"},"
     "\"centre\":{\"type\":\"coupling\",\"primary\":\"front\"}},"
     "\"driver\":{\"initial_speed\":10,\"steer\":[[0,0],[1,0.05]],\"drive_torque\":60},"
     "\"actuators\":{\"coupling\":[[0,0],[1,0],[1.2,400]],\"rear_brake_right\":[[0,0],[2,0],[2.2,"
     "20]]}}"},
    {"vehicle superposition",
     "{\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},\"vehicle\":\"toyota_new_ev\",\"duration\":4,"
     "\"driveline\":{\"mechanism\":\"superposition\"},"
     "\"driver\":{\"initial_speed\":16,\"steer\":[[0,0],[1,0.03]],\"drive_torque\":8},"
     "\"actuators\":{\"control_motor\":[[0,0],[2,0],[2.2,-20]]}}"},
};

static void bundled_scenarios(void)
{
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/scenarios", TVSIM_SOURCE_DIR);
    DIR *d = opendir(dir);
    CHECK(d != NULL, "scenarios/ exists");
    if (!d) return;
    int count = 0;
    for (struct dirent *de; (de = readdir(d));) {
        size_t n = strlen(de->d_name);
        if (n < 6 || strcmp(de->d_name + n - 5, ".json") != 0) continue;
        char rel[600];
        snprintf(rel, sizeof rel, "scenarios/%s", de->d_name);
        tu_run r = tu_run_file(rel);
        check_balance(&r, de->d_name, 1e-5); /* default tolerances: rtol 1e-5 */
        tu_free(&r);
        count++;
    }
    closedir(d);
    CHECK(count >= 10, "bundled scenarios found (%d)", count);
}

/* The clutch/brake power channels add up to the dissipated energy when they
 * are the only dissipation (a rig with the NTU friction brake). */
static void friction_power_channel(void)
{
    tu_run r = tu_run_json(
        "{\"mode\":\"rig\",\"duration\":1,\"output\":{\"rate\":2000},"
        "\"driveline\":{\"mechanism\":\"ntu\",\"params\":{\"brake_model\":\"friction\"}},"
        "\"rig\":{\"input_torque\":300,\"load_left\":10,\"load_right\":10,"
        "\"initial_case_speed\":20},\"actuators\":{\"tv_brake\":[[0,0],[0.2,0],[0.3,40]]}}");
    int c = tu_channel(&r, "power_brake_tv");
    double sum = 0.0;
    for (size_t i = 1; i < r.n; i++)
        sum += 0.5 * (r.data[i * r.width + c] + r.data[(i - 1) * r.width + c]) / 2000.0;
    CHECK_REL(sum, tu_last(&r, "energy_dissipated"), 2e-3,
              "integral of power_brake_tv = dissipation");
    CHECK(sum > 1.0, "the brake dissipated (%g J)", sum);
    tu_free(&r);
}

/* Lossy meshes (physics.md §4.3 eq. 6, eta = 0.97): the balance closes with
 * the mesh losses included, and they never put energy in. */
static void lossy_meshes(void)
{
    static const char *const mech[][2] = {{"superposition", "control_motor"},
                                          {"ntu", "tv_brake"},
                                          {"ayc", "clutch_1"},
                                          {"zf", "brake_right"},
                                          {"magna", "clutch_right"}};
    for (size_t i = 0; i < sizeof mech / sizeof mech[0]; i++) {
        char json[768];
        snprintf(json, sizeof json,
                 "{\"mode\":\"rig\",\"duration\":1,\"solver\":{\"rtol\":1e-9,\"atol\":1e-9},"
                 "\"driveline\":{\"mechanism\":\"%s\",\"params\":{\"mesh_efficiency\":0.97%s}},"
                 "\"rig\":{\"input_torque\":100,\"load_left\":10,\"load_right\":10,"
                 "\"initial_case_speed\":20},\"actuators\":{\"%s\":[[0,0],[0.2,0],[0.3,5]]}}",
                 mech[i][0], strcmp(mech[i][0], "ntu") == 0 ? ",\"brake_model\":\"friction\"" : "",
                 mech[i][1]);
        tu_run r = tu_run_json(json);
        check_balance(&r, mech[i][0], 1e-7);
        int c = tu_channel(&r, "power_mesh_loss");
        double lowest = 0.0, highest = 0.0;
        for (size_t k = 0; k < r.n; k++) {
            lowest = fmin(lowest, r.data[k * r.width + c]);
            highest = fmax(highest, r.data[k * r.width + c]);
        }
        CHECK(lowest > -1e-2, "%s: mesh losses never negative (min %g W)", mech[i][0], lowest);
        CHECK(highest > 0.0, "%s: meshes lose power (max %g W)", mech[i][0], highest);
        tu_free(&r);
    }
}

int main(void)
{
    friction_power_channel();
    lossy_meshes();
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        tu_run r = tu_run_json(cases[i][1]);
        check_balance(&r, cases[i][0], 1e-7); /* rtol 1e-9 */
        if (strstr(cases[i][0], "braking")) {
            CHECK(fabs(tu_last(&r, "vx")) < 0.05, "braked to a stop (vx %g)", tu_last(&r, "vx"));
            CHECK(fabs(tu_last(&r, "omega_fl")) < 1e-6, "locked wheel stays locked");
        }
        tu_free(&r);
    }
    bundled_scenarios();
    return tu_finish();
}
