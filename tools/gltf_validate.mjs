// The Khronos glTF-Validator's report on a glTF or GLB file.
//
//   node tools/gltf_validate.mjs FILE
//
// prints the validator's JSON report (issues.numErrors, issues.numWarnings, issues.messages, ...).
// tests/test_gltf.py runs it to check the export against the glTF 2.0 rules. The validator comes
// from tools/js: install it with `npm ci --prefix tools/js`.
import { readFileSync } from 'node:fs';

const validator = new URL('./js/node_modules/gltf-validator/index.js', import.meta.url);
const { validateBytes } = (await import(validator)).default;

const [file] = process.argv.slice(2);
const report = await validateBytes(new Uint8Array(readFileSync(file)), {
  uri: file,
  maxIssues: 0, // all of them
  externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}: none expected`)),
});
console.log(JSON.stringify(report));
