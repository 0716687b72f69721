// ESLint (flat config) for the dashboard's modules (web/js) and its browser tests
// (tests/browser). Run from the repository root:
//   web/node_modules/.bin/eslint --config web/eslint.config.js web/js tests/browser
// ctest runs the same as `lint.eslint` (label lint).
import js from '@eslint/js';
import globals from 'globals';

const rules = {
  eqeqeq: ['error', 'always', { null: 'ignore' }], // `v == null`: null or undefined
  'no-var': 'error',
  'prefer-const': ['error', { destructuring: 'all' }],
  'no-unused-vars': ['error', { args: 'after-used', caughtErrors: 'none' }],
  'no-shadow': 'error',
  'no-implicit-globals': 'error',
  'no-throw-literal': 'error',
};

export default [
  // lint-fixtures: files made to fail, for lint.eslint_selftest (which passes --no-ignore).
  { ignores: ['**/node_modules/**', 'tests/browser/lint-fixtures/**'] },
  js.configs.recommended,
  {
    // The page: plain ES modules in the browser; uPlot is a global from its IIFE build.
    files: ['web/js/**/*.js'],
    languageOptions: { ecmaVersion: 2022, sourceType: 'module', globals: { ...globals.browser, uPlot: 'readonly' } },
    rules,
  },
  {
    // The tests run in node; the functions they hand to the page run in the browser.
    files: ['tests/browser/**/*.mjs'],
    languageOptions: { ecmaVersion: 2022, sourceType: 'module', globals: { ...globals.node, ...globals.browser } },
    rules,
  },
  {
    files: ['web/eslint.config.js'],
    languageOptions: { ecmaVersion: 2022, sourceType: 'module', globals: globals.node },
    rules,
  },
];
