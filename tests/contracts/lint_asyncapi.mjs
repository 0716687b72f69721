// Validates an AsyncAPI document with @asyncapi/parser (its JSON Schema of the
// spec plus its Spectral rules). Every diagnostic is printed; any error, or any
// warning unless --allow-warnings, fails. Used by ctest `lint.asyncapi`.
//   node lint_asyncapi.mjs docs/api/asyncapi.json
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
const { Parser, DiagnosticSeverity } = require('@asyncapi/parser');

const args = process.argv.slice(2);
const allowWarnings = args.includes('--allow-warnings');
const file = args.find((a) => !a.startsWith('--'));
if (!file) {
  console.error('usage: node lint_asyncapi.mjs [--allow-warnings] FILE.json');
  process.exit(2);
}
const text = readFileSync(file, 'utf8');
const parser = new Parser();
const { document, diagnostics } = await parser.parse(text, {
  source: pathToFileURL(resolve(file)).href,
});
const names = ['error', 'warning', 'information', 'hint'];
let errors = 0;
let warnings = 0;
for (const d of diagnostics) {
  const where = (d.path || []).join('/');
  console.log(`${names[d.severity] || d.severity} ${d.code}: ${d.message} at /${where}`);
  if (d.severity === DiagnosticSeverity.Error) errors++;
  else if (d.severity === DiagnosticSeverity.Warning) warnings++;
}
if (!document) errors = Math.max(errors, 1);
if (document) {
  const n = document.allMessages().length;
  const ops = document.allOperations().length;
  console.log(`${file}: AsyncAPI ${document.version()}, ${n} messages, ${ops} operations`);
}
console.log(`${errors} errors, ${warnings} warnings`);
process.exit(errors || (warnings && !allowWarnings) ? 1 : 0);
