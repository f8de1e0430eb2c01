// Validate glTF/GLB files with the Khronos glTF validator; prints one JSON report per file.
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const files = process.argv.slice(2);
if (!files.length) {
  console.error("usage: node tools/validate.mjs FILE.glb...");
  process.exit(2);
}
const reports = [];
for (const file of files) {
  const data = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(data, { uri: file, maxIssues: 200 });
  reports.push({ file, issues: report.issues });
}
console.log(JSON.stringify(reports));
process.exit(reports.some((r) => r.issues.numErrors > 0) ? 1 : 0);
