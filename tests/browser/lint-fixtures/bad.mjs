// A file lint.eslint_selftest expects ESLint to refuse (ignored by lint.eslint):
// a global that does not exist, and a loose comparison.
export function bad(v) {
  if (v == 1) return undefinedThing;
  return v;
}
