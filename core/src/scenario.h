/* The scenario document's three stages, shared by the files that do them:
 *   scenario_parse.c     JSON -> definitions (the parameter tables, params.h)
 *   scenario_assemble.c  definitions -> the driveline network (mechanism.c's parts)
 *   scenario_check.c     cross-field rules and the network's solvability
 * scenario.c holds the public calls that run them in that order. */
#ifndef TVSIM_SCENARIO_H
#define TVSIM_SCENARIO_H

#include "params.h"

/* scenario.c: the scenario's inputs. */
int tvsim__scenario_signal_index(const tvsim_scenario *sc, const char *name);
/* An input by name: the existing one, or a new one with this unit and range;
 * returns its index, or -1 when there is no room. */
int tvsim__scenario_add_input(tvsim_scenario *sc, const char *name, const char *unit, double min,
                              double max);
/* The same, with a default value (has_default). */
int tvsim__scenario_add_input_default(tvsim_scenario *sc, const char *name, const char *unit,
                                      double min, double max, double value);

/* scenario_parse.c: read the document into sc (defaults already in it). A
 * custom mechanism's /driveline object is left in *custom for assembly. */
int tvsim__scenario_parse_document(tvsim__jv *jv, const cJSON *root, tvsim_scenario *sc,
                                   const cJSON **custom);
/* A custom mechanism's links, constraints and elements, added to sc's network. */
int tvsim__scenario_parse_custom(tvsim__jv *jv, const cJSON *d, tvsim_scenario *sc);

/* scenario_assemble.c */
/* Both driveline forms end up per axle; each mechanism's actuators become inputs. */
int tvsim__scenario_axle_inputs(tvsim__jv *jv, tvsim_scenario *sc);
/* Wheels, the mechanisms, the centre unit, drive and service brakes as one network. */
int tvsim__scenario_assemble(tvsim_scenario *sc, const cJSON *custom, tvsim__jv *jv);
extern const char *const tvsim__axle_prefix[2];

/* scenario_check.c */
/* Members that parse but that this mode, model or mechanism would ignore. */
int tvsim__scenario_check_unused(tvsim__jv *jv, const cJSON *root, const tvsim_scenario *sc);
/* Rules between the members of one mechanism's parameters (Magna's overdrive). */
int tvsim__scenario_check_mechanism(tvsim__jv *jv, const char *path, tvsim__mechanism mech,
                                    const tvsim__mechanism_params *m);
/* The network can be solved: independent constraints and a regular reduced
 * inertia matrix (physics.md §1), without building a CVODE session. */
int tvsim__scenario_check_network(const tvsim_scenario *sc, tvsim_error *err);

#endif /* TVSIM_SCENARIO_H */
