// Validate a glTF/GLB file with the Khronos validator; prints the JSON report's issue summary.
// usage: node validate.mjs FILE
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const path = process.argv[2];
const data = new Uint8Array(await readFile(path));
const report = await validator.validateBytes(data, { maxIssues: 200 });
console.log(JSON.stringify({ issues: report.issues, info: report.info }));
