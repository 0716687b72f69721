# Redocly CLI configuration for `lint.openapi` (tests/contracts/CMakeLists.txt):
# the recommended rules with every warning an error, less three rules:
# - no-invalid-media-type-examples: its validator rejects valid scenario examples
#   (unevaluatedProperties under if/then/else); check_contracts.py validates every
#   example against its schema with python3-jsonschema instead.
# - no-illogical-composition-keywords, no-required-schema-properties-undefined:
#   heuristics that fire on the scenario schema's mechanism conditions
#   (if/then on `required`), which schema.scenario checks against the corpora.
extends:
  - recommended-strict
rules:
  no-invalid-media-type-examples: off
  no-illogical-composition-keywords: off
  no-required-schema-properties-undefined: off
