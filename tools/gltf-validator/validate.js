// Validates each .glb/.gltf named on the command line with the Khronos glTF-Validator and
// prints one JSON line per file: {"file", "errors", "warnings", "infos", "messages"}.
// Exits 1 when a file has an error or cannot be read.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function validate(file) {
  const data = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(path.dirname(file), decodeURIComponent(uri)), (err, bytes) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(bytes)));
      }),
  });
  const issues = report.issues;
  const messages = issues.messages
    .filter((m) => m.severity === 0)
    .map((m) => `${m.code} ${m.pointer || ''}: ${m.message}`);
  return {
    file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    messages,
  };
}

(async () => {
  let failed = false;
  for (const file of process.argv.slice(2)) {
    try {
      const r = await validate(file);
      if (r.errors > 0) failed = true;
      console.log(JSON.stringify(r));
    } catch (e) {
      failed = true;
      console.log(JSON.stringify({ file, errors: -1, messages: [String(e)] }));
    }
  }
  process.exit(failed ? 1 : 0);
})();
