/* The JSON Schema (draft 2020-12) of scenario documents, generated from the
 * parameter tables (params.h) so that editors and other tools check what the
 * parser checks: members, types, ranges, units (in descriptions and
 * "x-unit"), defaults, and the members each mechanism and manoeuvre reads.
 * Rules between members (docs/scenario.md "Errors") stay the parser's. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "params.h"
#include "tvsim/json.h"

static void describe(cJSON *o, const tvsim__param *p)
{
    char text[2048];
    if (p->unit && strcmp(p->unit, "1") != 0)
        snprintf(text, sizeof text, "%s [%s]", p->doc, p->unit);
    else
        snprintf(text, sizeof text, "%s", p->doc);
    cJSON_AddStringToObject(o, "description", text);
    if (p->unit) cJSON_AddStringToObject(o, "x-unit", p->unit);
}

static void number_range(cJSON *o, const tvsim__param *p)
{
    cJSON_AddNumberToObject(o, (p->flags & TVSIM__JV_GT) ? "exclusiveMinimum" : "minimum", p->min);
    cJSON_AddNumberToObject(o, (p->flags & TVSIM__JV_LT) ? "exclusiveMaximum" : "maximum", p->max);
}

/* A time table: a constant, or [[t, value], ...] (docs/scenario.md "Time tables"). */
static cJSON *table_schema(const tvsim__param *p)
{
    cJSON *o = cJSON_CreateObject();
    cJSON *any = cJSON_AddArrayToObject(o, "oneOf");
    cJSON *num = cJSON_CreateObject();
    cJSON_AddStringToObject(num, "type", "number");
    number_range(num, p);
    cJSON_AddItemToArray(any, num);
    cJSON *arr = cJSON_CreateObject();
    cJSON_AddStringToObject(arr, "type", "array");
    cJSON_AddNumberToObject(arr, "minItems", 1);
    cJSON_AddNumberToObject(arr, "maxItems", TVSIM__MAX_TABLE);
    cJSON *pair = cJSON_AddObjectToObject(arr, "items");
    cJSON_AddStringToObject(pair, "type", "array");
    cJSON_AddNumberToObject(pair, "minItems", 2);
    cJSON_AddNumberToObject(pair, "maxItems", 2);
    cJSON *prefix = cJSON_AddArrayToObject(pair, "prefixItems");
    cJSON *t = cJSON_CreateObject();
    cJSON_AddStringToObject(t, "type", "number");
    cJSON_AddNumberToObject(t, "minimum", 0);
    cJSON_AddNumberToObject(t, "maximum", 1e6);
    cJSON_AddStringToObject(t, "description", "time [s], never decreasing");
    cJSON_AddItemToArray(prefix, t);
    cJSON *v = cJSON_CreateObject();
    cJSON_AddStringToObject(v, "type", "number");
    number_range(v, p);
    cJSON_AddItemToArray(prefix, v);
    cJSON_AddItemToArray(any, arr);
    return o;
}

static cJSON *ref(const char *def)
{
    char text[128];
    cJSON *o = cJSON_CreateObject();
    snprintf(text, sizeof text, "#/$defs/%s", def);
    cJSON_AddStringToObject(o, "$ref", text);
    return o;
}

/* The def an object member points to; NULL: any object. */
static const char *object_def(const tvsim__section *s, const char *key)
{
    static const struct {
        const char *section, *key, *def;
    } map[] = {
        {"root", "output", "output"},
        {"root", "solver", "solver"},
        {"root", "road", "road"},
        {"root", "driveline", "driveline"},
        {"root", "driver", "driver"},
        {"root", "rig", "rig"},
        {"root", "actuators", "actuators"},
        {"root", "controller", "controller"},
        {"vehicle", "tire", "tire"},
        {"vehicle", "tire_front", "tire"},
        {"vehicle", "tire_rear", "tire"},
        {"vehicle", "motor", "motor"},
        {"vehicle", "control_motor", "control_motor"},
        {"motor", "pmsm", "pmsm"},
        {"driveline", "front", "axle"},
        {"driveline", "rear", "axle"},
        {"driveline", "centre", "centre"},
        {"driver", "manoeuvre", "manoeuvre"},
        {"controller", "speed", "speed"},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++)
        if (!strcmp(map[i].section, s->id) && !strcmp(map[i].key, key)) return map[i].def;
    return NULL;
}

static cJSON *special_schema(const tvsim__section *s, const tvsim__param *p)
{
    cJSON *o = cJSON_CreateObject();
    if (!strcmp(s->id, "root") && !strcmp(p->key, "vehicle")) {
        cJSON *any = cJSON_AddArrayToObject(o, "oneOf");
        cJSON *names = cJSON_CreateObject();
        cJSON *e = cJSON_AddArrayToObject(names, "enum");
        for (size_t i = 0; tvsim__vehicle_preset_names(i); i++)
            cJSON_AddItemToArray(e, cJSON_CreateString(tvsim__vehicle_preset_names(i)));
        cJSON_AddItemToArray(any, names);
        cJSON_AddItemToArray(any, ref("vehicle"));
    } else if (!strcmp(s->id, "road") && !strcmp(p->key, "mu")) {
        cJSON *any = cJSON_AddArrayToObject(o, "oneOf");
        cJSON *one = cJSON_CreateObject();
        cJSON_AddStringToObject(one, "type", "number");
        number_range(one, p);
        cJSON_AddItemToArray(any, one);
        cJSON *four = cJSON_CreateObject();
        cJSON_AddStringToObject(four, "type", "array");
        cJSON_AddNumberToObject(four, "minItems", 4);
        cJSON_AddNumberToObject(four, "maxItems", 4);
        cJSON *item = cJSON_AddObjectToObject(four, "items");
        cJSON_AddStringToObject(item, "type", "number");
        number_range(item, p);
        cJSON_AddItemToArray(any, four);
    } else if (!strcmp(p->key, "efficiency_map")) {
        cJSON_AddStringToObject(o, "type", "object");
        cJSON_AddBoolToObject(o, "additionalProperties", 0);
        cJSON *req = cJSON_AddArrayToObject(o, "required");
        cJSON *props = cJSON_AddObjectToObject(o, "properties");
        static const char *const k[] = {"speed", "torque", "efficiency"};
        for (int i = 0; i < 3; i++) {
            cJSON_AddItemToArray(req, cJSON_CreateString(k[i]));
            cJSON *a = cJSON_AddObjectToObject(props, k[i]);
            cJSON_AddStringToObject(a, "type", "array");
            cJSON_AddNumberToObject(a, "minItems", 1);
            cJSON_AddNumberToObject(a, "maxItems", TVSIM__MAP_MAX);
            cJSON *it = cJSON_AddObjectToObject(a, "items");
            if (i < 2) {
                cJSON_AddStringToObject(it, "type", "number");
                cJSON_AddNumberToObject(it, "minimum", 0);
            } else {
                cJSON_AddStringToObject(it, "type", "array");
                cJSON *x = cJSON_AddObjectToObject(it, "items");
                cJSON_AddStringToObject(x, "type", "number");
                cJSON_AddNumberToObject(x, "exclusiveMinimum", 0);
                cJSON_AddNumberToObject(x, "maximum", 1);
            }
        }
    } else if (!strcmp(s->id, "driveline")) {
        /* A custom mechanism's lists (docs/scenario.md "Custom mechanisms"). */
        char def[64];
        snprintf(def, sizeof def, "custom_%s", p->key);
        cJSON_AddStringToObject(o, "type", "array");
        cJSON_AddItemToObject(o, "items", ref(def));
    }
    return o;
}

static cJSON *row_schema(const tvsim__section *s, const tvsim__param *p)
{
    cJSON *o;
    switch (p->type) {
    case TVSIM__P_NUMBER:
    case TVSIM__P_LONG:
        o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "type",
                                p->type == TVSIM__P_LONG || (p->flags & TVSIM__JV_INT) ? "integer"
                                                                                       : "number");
        number_range(o, p);
        if (s->defaults && !p->def_text && !p->variant_def[0].variants)
            cJSON_AddNumberToObject(o, "default", p->def);
        break;
    case TVSIM__P_BOOL:
        o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "type", "boolean");
        if (s->defaults) cJSON_AddBoolToObject(o, "default", p->def != 0.0);
        break;
    case TVSIM__P_ENUM: {
        o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "type", "string");
        cJSON *e = cJSON_AddArrayToObject(o, "enum");
        for (int k = 0; p->choices[k]; k++)
            cJSON_AddItemToArray(e, cJSON_CreateString(p->choices[k]));
        if (s->defaults && !(p->flags & TVSIM__P_BYCODE))
            cJSON_AddStringToObject(o, "default", p->choices[(int)p->def]);
        break;
    }
    case TVSIM__P_STRING:
        o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "type", "string");
        cJSON_AddNumberToObject(o, "maxLength", (double)(p->size - 1));
        if (!strcmp(s->id, "vehicle") && !strcmp(p->key, "preset")) {
            cJSON *e = cJSON_AddArrayToObject(o, "enum");
            for (size_t i = 0; tvsim__vehicle_preset_names(i); i++)
                cJSON_AddItemToArray(e, cJSON_CreateString(tvsim__vehicle_preset_names(i)));
        }
        if (p->def_text) cJSON_AddStringToObject(o, "default", p->def_text);
        break;
    case TVSIM__P_TABLE:
        o = table_schema(p);
        break;
    case TVSIM__P_OBJECT: {
        const char *def = object_def(s, p->key);
        if (def) {
            o = ref(def);
        } else {
            o = cJSON_CreateObject();
            cJSON_AddStringToObject(o, "type", "object");
        }
        break;
    }
    default:
        o = special_schema(s, p);
        break;
    }
    describe(o, p);
    return o;
}

/* An object with the rows variant v reads (-1: every row). */
static cJSON *section_schema(const tvsim__section *s, int variant)
{
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "type", "object");
    if (s->path[0]) cJSON_AddStringToObject(o, "x-path", s->path);
    cJSON *props = cJSON_AddObjectToObject(o, "properties");
    for (int i = 0; i < s->n_rows; i++)
        if (tvsim__param_used(&s->rows[i], variant))
            cJSON_AddItemToObject(props, s->rows[i].key, row_schema(s, &s->rows[i]));
    cJSON_AddBoolToObject(o, "additionalProperties", 0);
    return o;
}

/* if (obj.key == value, or key absent when absent_too) then obj.member is $ref def. */
static cJSON *when(const char *key, const char *value, int absent_too, const char *member,
                   const char *def)
{
    cJSON *rule = cJSON_CreateObject();
    cJSON *cond = cJSON_AddObjectToObject(rule, "if");
    if (absent_too) {
        cJSON *any = cJSON_AddArrayToObject(cond, "anyOf");
        cJSON *missing = cJSON_CreateObject();
        cJSON *req = cJSON_AddArrayToObject(cJSON_AddObjectToObject(missing, "not"), "required");
        cJSON_AddItemToArray(req, cJSON_CreateString(key));
        cJSON_AddItemToArray(any, missing);
        cJSON *is = cJSON_CreateObject();
        cJSON_AddStringToObject(
            cJSON_AddObjectToObject(cJSON_AddObjectToObject(is, "properties"), key), "const",
            value);
        cJSON_AddItemToArray(any, is);
    } else {
        cJSON_AddStringToObject(
            cJSON_AddObjectToObject(cJSON_AddObjectToObject(cond, "properties"), key), "const",
            value);
        cJSON_AddItemToArray(cJSON_AddArrayToObject(cond, "required"), cJSON_CreateString(key));
    }
    cJSON *then = cJSON_AddObjectToObject(rule, "then");
    cJSON_AddItemToObject(cJSON_AddObjectToObject(then, "properties"), member, ref(def));
    return rule;
}

/* Rules between members that JSON Schema can state (docs/scenario.md "Errors");
 * the parser states them too, with better messages. */
static const char custom_defs[] =
    "{\"custom_links\": {\"type\": \"object\", \"additionalProperties\": false,"
    " \"properties\": {\"name\": {\"type\": \"string\", \"minLength\": 1, \"maxLength\": 31,"
    " \"not\": {\"const\": \"ground\"}},"
    " \"inertia\": {\"type\": \"number\", \"minimum\": 0, \"maximum\": 1000, \"x-unit\": "
    "\"kg*m^2\"}}},"
    " \"custom_constraints\": {\"type\": \"object\", \"required\": [\"type\"], \"oneOf\": ["
    " {\"required\": [\"a\", \"b\"], \"additionalProperties\": false, \"properties\": {\"type\": "
    "{\"const\": \"ratio\"},"
    " \"a\": {\"type\": \"string\"}, \"b\": {\"type\": \"string\"},"
    " \"ratio\": {\"type\": \"number\", \"minimum\": -1000, \"maximum\": 1000}}},"
    " {\"required\": [\"left\", \"right\", \"case\"], \"additionalProperties\": false, "
    "\"properties\": {\"type\": {\"const\": \"bevel\"},"
    " \"left\": {\"type\": \"string\"}, \"right\": {\"type\": \"string\"}, \"case\": {\"type\": "
    "\"string\"}}},"
    " {\"required\": [\"sun\", \"ring\", \"carrier\"], \"additionalProperties\": false, "
    "\"properties\": {\"type\": {\"const\": \"willis\"},"
    " \"sun\": {\"type\": \"string\"}, \"ring\": {\"type\": \"string\"}, \"carrier\": {\"type\": "
    "\"string\"},"
    " \"k\": {\"type\": \"number\", \"exclusiveMinimum\": 0, \"maximum\": 1000}}},"
    " {\"required\": [\"motor\", \"left\", \"right\"], \"additionalProperties\": false, "
    "\"properties\": {\"type\": {\"const\": "
    "\"superposition\"},"
    " \"motor\": {\"type\": \"string\"}, \"left\": {\"type\": \"string\"}, \"right\": {\"type\": "
    "\"string\"},"
    " \"ratio\": {\"type\": \"number\", \"exclusiveMinimum\": 0, \"maximum\": 1000}}},"
    " {\"required\": [\"gear\", \"carrier\", \"planet\"], \"additionalProperties\": false, "
    "\"properties\": {\"type\": {\"const\": "
    "\"gear_on_carrier\"},"
    " \"gear\": {\"type\": \"string\"}, \"carrier\": {\"type\": \"string\"}, \"planet\": "
    "{\"type\": \"string\"},"
    " \"gear_radius\": {\"type\": \"number\", \"exclusiveMinimum\": 0, \"maximum\": 10},"
    " \"planet_radius\": {\"type\": \"number\", \"exclusiveMinimum\": 0, \"maximum\": 10},"
    " \"sign\": {\"enum\": [-1, 1]}}}]},"
    " \"custom_elements\": {\"type\": \"object\", \"required\": [\"type\"], \"oneOf\": ["
    " {\"required\": [\"link\", \"signal\"], \"additionalProperties\": false, \"properties\": "
    "{\"type\": {\"const\": \"torque\"},"
    " \"name\": {\"type\": \"string\", \"maxLength\": 31}, \"link\": {\"type\": \"string\"},"
    " \"signal\": {\"type\": \"string\"}, \"gain\": {\"type\": \"number\", \"minimum\": -10000,"
    " \"maximum\": 10000}}},"
    " {\"required\": [\"a\", \"b\", \"signal\"], \"additionalProperties\": false, \"properties\": "
    "{\"type\": {\"const\": \"friction\"},"
    " \"name\": {\"type\": \"string\", \"maxLength\": 31}, \"a\": {\"type\": \"string\"},"
    " \"b\": {\"type\": \"string\"}, \"c_a\": {\"type\": \"number\", \"minimum\": -1000,"
    " \"maximum\": 1000}, \"c_b\": {\"type\": \"number\", \"minimum\": -1000, \"maximum\": 1000},"
    " \"signal\": {\"type\": \"string\"}, \"gain\": {\"type\": \"number\", \"minimum\": -10000,"
    " \"maximum\": 10000}}},"
    " {\"required\": [\"link\", \"signal\"], \"additionalProperties\": false, \"properties\": "
    "{\"type\": {\"const\": \"motor\"},"
    " \"name\": {\"type\": \"string\", \"maxLength\": 31}, \"link\": {\"type\": \"string\"},"
    " \"signal\": {\"type\": \"string\"}, \"gain\": {\"type\": \"number\", \"minimum\": -10000,"
    " \"maximum\": 10000}, \"ratio\": {\"type\": \"number\", \"exclusiveMinimum\": 0,"
    " \"maximum\": 1000}, \"max_torque\": {\"type\": \"number\", \"exclusiveMinimum\": 0,"
    " \"maximum\": 100000}, \"max_speed\": {\"type\": \"number\", \"exclusiveMinimum\": 0,"
    " \"maximum\": 100000}, \"max_power\": {\"type\": \"number\", \"exclusiveMinimum\": 0,"
    " \"maximum\": 10000000}}}]}}";

static const char root_rules[] =
    "[{\"if\": {\"required\": [\"mode\"], \"properties\": {\"mode\": {\"const\": \"rig\"}}},"
    "  \"then\": {\"properties\": {\"vehicle\": false, \"driver\": false, \"road\": false,"
    "   \"controller\": false, \"model\": {\"const\": \"two_track\"},"
    "   \"driveline\": {\"properties\": {\"front\": false, \"rear\": false, \"axle\": false,"
    "    \"mechanism\": {\"not\": {\"enum\": [\"in_wheel\", \"none\"]}}}}}},"
    "  \"else\": {\"properties\": {\"rig\": false, \"driveline\": {\"properties\": {"
    "   \"params\": {\"properties\": {\"final_drive_ratio\": false}},"
    "   \"front\": {\"properties\": {\"params\": {\"properties\": {\"final_drive_ratio\": "
    "false}}}},"
    "   \"rear\": {\"properties\": {\"params\": {\"properties\": {\"final_drive_ratio\": "
    "false}}}}}}}}},"
    " {\"if\": {\"required\": [\"model\"], \"properties\": {\"model\": {\"const\": "
    "\"single_track\"}}},"
    "  \"then\": {\"properties\": {\"driveline\": false, \"controller\": false,"
    "   \"driver\": {\"properties\": {\"initial_speed\": {\"exclusiveMinimum\": 0.5}}}}},"
    "  \"else\": {\"properties\": {\"actuators\": {\"properties\": {\"yaw_moment\": false}}}}}]";

static const char driveline_rules[] =
    "[{\"if\": {\"anyOf\": [{\"required\": [\"front\"]}, {\"required\": [\"rear\"]}]},"
    "  \"then\": {\"properties\": {\"mechanism\": false, \"axle\": false, \"params\": false,"
    "   \"links\": false, \"constraints\": false, \"elements\": false, \"input\": false}}},"
    " {\"if\": {\"required\": [\"mechanism\"], \"properties\": {\"mechanism\": {\"const\": "
    "\"custom\"}}},"
    "  \"else\": {\"properties\": {\"links\": false, \"constraints\": false, \"elements\": false,"
    "   \"input\": false}}},"
    " {\"if\": {\"required\": [\"mechanism\"], \"properties\": {\"mechanism\": {\"enum\": "
    "[\"custom\", \"in_wheel\"]}}},"
    "  \"then\": {\"properties\": {\"axle\": false}}}]";

static const char centre_rules[] =
    "[{\"if\": {\"required\": [\"type\"], \"properties\": {\"type\": {\"const\": "
    "\"coupling\"}}},"
    "  \"then\": {\"properties\": {\"inertia\": false, \"front_share\": false}},"
    "  \"else\": {\"properties\": {\"primary\": false}}},"
    " {\"if\": {\"required\": [\"type\"], \"properties\": {\"type\": {\"const\": "
    "\"locked\"}}},"
    "  \"then\": {\"properties\": {\"front_share\": false}}}]";

static void add_rules(cJSON *o, const char *text)
{
    cJSON *rules = cJSON_Parse(text);
    cJSON *all = cJSON_GetObjectItemCaseSensitive(o, "allOf");
    if (!all) all = cJSON_AddArrayToObject(o, "allOf");
    cJSON *r;
    while (rules && (r = cJSON_DetachItemFromArray(rules, 0)))
        cJSON_AddItemToArray(all, r);
    cJSON_Delete(rules);
}

/* Every input /actuators can set: the built-ins, each mechanism's (plain and with
 * an axle prefix), the coupling's, and the controller's live parameters. */
static cJSON *actuators_schema(void)
{
    cJSON *o = section_schema(&tvsim__section_actuators, -1);
    cJSON *props = cJSON_GetObjectItemCaseSensitive(o, "properties");
    static const char *const prefixes[] = {"", "front_", "rear_"};
    for (int m = 0; m < TVSIM__MECH_COUNT; m++) {
        int n = 0;
        const tvsim__actuator_def *act = tvsim__mechanism_actuators((tvsim__mechanism)m, &n);
        for (int k = 0; k < n; k++)
            for (int x = 0; x < 3; x++) {
                char name[96];
                snprintf(name, sizeof name, "%s%s", prefixes[x], act[k].name);
                if (cJSON_GetObjectItemCaseSensitive(props, name)) continue;
                tvsim__param p = {.key = act[k].name,
                                  .type = TVSIM__P_TABLE,
                                  .min = act[k].signed_command ? -act[k].max : 0.0,
                                  .max = act[k].max,
                                  .unit = act[k].unit,
                                  .doc = act[k].doc};
                cJSON *t = table_schema(&p);
                describe(t, &p);
                cJSON_AddItemToObject(props, name, t);
            }
    }
    tvsim__param coupling = {.key = "coupling",
                             .type = TVSIM__P_TABLE,
                             .min = 0,
                             .max = 1e4,
                             .unit = "N*m",
                             .doc =
                                 "capacity of the centre coupling clutch between the axle cases"};
    cJSON *t = table_schema(&coupling);
    describe(t, &coupling);
    cJSON_AddItemToObject(props, "coupling", t);
    const tvsim__section *ctrl[] = {&tvsim__section_controller, &tvsim__section_speed};
    for (int c = 0; c < 2; c++)
        for (int i = 0; i < ctrl[c]->n_rows; i++) {
            tvsim__param p = ctrl[c]->rows[i];
            if (!p.input) continue;
            p.type = TVSIM__P_TABLE;
            cJSON *ti = table_schema(&p);
            describe(ti, &p);
            cJSON_AddItemToObject(props, p.input, ti);
        }
    return o;
}

char *tvsim_scenario_schema_json(void)
{
    cJSON *root = section_schema(&tvsim__section_root, -1);
    cJSON_AddStringToObject(root, "$schema", "https://json-schema.org/draft/2020-12/schema");
    cJSON_AddStringToObject(root, "$id", "urn:tvsim:schema:scenario");
    cJSON_AddStringToObject(root, "title", "TVSim scenario document");
    cJSON_AddStringToObject(root, "description",
                            "A simulation scenario (docs/scenario.md), generated from the "
                            "parameter tables. SI units; x-unit names each number's unit.");
    cJSON *defs = cJSON_AddObjectToObject(root, "$defs");
    static const struct {
        const tvsim__section *s;
        const char *def;
        int variant;
    } plain[] = {
        {&tvsim__section_output, "output", -1},
        {&tvsim__section_solver, "solver", -1},
        {&tvsim__section_vehicle, "vehicle", -1},
        {&tvsim__section_tire, "tire", -1},
        {&tvsim__section_motor, "motor", TVSIM__MOTOR_MAIN},
        {&tvsim__section_motor, "control_motor", TVSIM__MOTOR_CONTROL},
        {&tvsim__section_pmsm, "pmsm", -1},
        {&tvsim__section_road, "road", -1},
        {&tvsim__section_centre, "centre", -1},
        {&tvsim__section_driver, "driver", -1},
        {&tvsim__section_rig, "rig", -1},
        {&tvsim__section_controller, "controller", -1},
        {&tvsim__section_speed, "speed", -1},
    };
    for (size_t i = 0; i < sizeof plain / sizeof plain[0]; i++)
        cJSON_AddItemToObject(defs, plain[i].def, section_schema(plain[i].s, plain[i].variant));
    cJSON_AddItemToObject(defs, "actuators", actuators_schema());
    cJSON *custom = cJSON_Parse(custom_defs), *c;
    while (custom && (c = custom->child)) {
        cJSON_DetachItemViaPointer(custom, c);
        cJSON_AddItemToObject(defs, c->string, c);
    }
    cJSON_Delete(custom);
    add_rules(root, root_rules);
    add_rules(cJSON_GetObjectItemCaseSensitive(defs, "centre"), centre_rules);
    /* Mechanism parameters, one def per mechanism, chosen by "mechanism". */
    char name[64];
    for (int m = 0; tvsim__mechanism_names[m]; m++) {
        snprintf(name, sizeof name, "params_%s", tvsim__mechanism_names[m]);
        cJSON_AddItemToObject(defs, name, section_schema(&tvsim__section_mechanism, m));
    }
    cJSON *dl = section_schema(&tvsim__section_driveline, -1);
    cJSON *axle = section_schema(&tvsim__section_axle, -1);
    cJSON *dl_rules = cJSON_AddArrayToObject(dl, "allOf");
    cJSON *axle_rules = cJSON_AddArrayToObject(axle, "allOf");
    for (int m = 0; tvsim__mechanism_names[m]; m++) {
        snprintf(name, sizeof name, "params_%s", tvsim__mechanism_names[m]);
        cJSON_AddItemToArray(dl_rules,
                             when("mechanism", tvsim__mechanism_names[m], m == 0, "params", name));
        if (m != TVSIM__MECH_IN_WHEEL && m != TVSIM__MECH_CUSTOM)
            cJSON_AddItemToArray(
                axle_rules, when("mechanism", tvsim__mechanism_names[m], m == 0, "params", name));
    }
    add_rules(dl, driveline_rules);
    cJSON *dep = cJSON_AddArrayToObject(cJSON_AddObjectToObject(dl, "dependentRequired"), "centre");
    cJSON_AddItemToArray(dep, cJSON_CreateString("front"));
    cJSON_AddItemToArray(dep, cJSON_CreateString("rear"));
    /* An axle takes any built-in but those that describe the whole driveline. */
    cJSON *am = cJSON_GetObjectItemCaseSensitive(
        cJSON_GetObjectItemCaseSensitive(axle, "properties"), "mechanism");
    cJSON *allowed = cJSON_CreateArray();
    for (int m = 0; tvsim__mechanism_names[m]; m++)
        if (m != TVSIM__MECH_IN_WHEEL && m != TVSIM__MECH_CUSTOM)
            cJSON_AddItemToArray(allowed, cJSON_CreateString(tvsim__mechanism_names[m]));
    cJSON_ReplaceItemInObject(am, "enum", allowed);
    cJSON_AddItemToObject(defs, "driveline", dl);
    cJSON_AddItemToObject(defs, "axle", axle);
    /* Manoeuvres, one def per type, chosen by "type" (required). */
    cJSON *man = cJSON_CreateObject();
    cJSON_AddStringToObject(man, "type", "object");
    cJSON_AddItemToArray(cJSON_AddArrayToObject(man, "required"), cJSON_CreateString("type"));
    cJSON *one = cJSON_AddArrayToObject(man, "oneOf");
    for (int t = 0; tvsim__manoeuvre_names[t]; t++) {
        cJSON *def = section_schema(&tvsim__section_manoeuvre, t);
        cJSON *type = cJSON_GetObjectItemCaseSensitive(
            cJSON_GetObjectItemCaseSensitive(def, "properties"), "type");
        cJSON_DeleteItemFromObject(type, "enum");
        cJSON_AddStringToObject(type, "const", tvsim__manoeuvre_names[t]);
        snprintf(name, sizeof name, "manoeuvre_%s", tvsim__manoeuvre_names[t]);
        cJSON_AddItemToObject(defs, name, def);
        cJSON_AddItemToArray(one, ref(name));
    }
    cJSON_AddItemToObject(defs, "manoeuvre", man);
    char *text = tvsim_json_print(root, 1);
    cJSON_Delete(root);
    return text;
}
