// Validate glTF 2.0 files with the Khronos glTF-Validator (npm package gltf-validator).
// Usage: node tools/gltf_validate.mjs FILE.glb [FILE.gltf ...]
// The package is looked up in $FACADE3D_NODE_PREFIX/node_modules (default ~/.cache/facade3d-node),
// where `npm install --prefix ~/.cache/facade3d-node gltf-validator` puts it.
// Prints one JSON report per line ({"file", "errors", "warnings", "infos", "hints", "messages"});
// exit status 1 when a file has an error.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { homedir } from "node:os";
import { join, resolve } from "node:path";

const prefix = process.env.FACADE3D_NODE_PREFIX || join(homedir(), ".cache", "facade3d-node");
const require = createRequire(join(resolve(prefix), "node_modules", "noop.js"));
const validator = require("gltf-validator");

let failed = false;
for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), { maxIssues: 100 });
  const issues = report.issues;
  failed ||= issues.numErrors > 0;
  console.log(JSON.stringify({
    file, validator: report.validatorVersion, errors: issues.numErrors, warnings: issues.numWarnings,
    infos: issues.numInfos, hints: issues.numHints, messages: issues.messages,
  }));
}
process.exit(failed ? 1 : 0);
