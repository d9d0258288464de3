// The Khronos glTF validator (vendored from npm by tools/vendor_web.py) on one file:
// prints its report's counts and first messages as JSON; exit 1 where it found errors.
"use strict";
const fs = require("fs");
const path = require("path");
const validator = require(path.join(__dirname, "vendor", "gltf-validator"));

validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2]))).then((report) => {
  const issues = report.issues;
  console.log(JSON.stringify({ errors: issues.numErrors, warnings: issues.numWarnings,
                               messages: issues.messages.slice(0, 20) }));
  process.exit(issues.numErrors ? 1 : 0);
}).catch((error) => { console.error(String(error)); process.exit(2); });
