// Writes every JSON Schema that npm's @foxglove/schemas exports (the version package-lock.json
// pins) to jsonschema/<Name>.json, for the tests that validate trajx-rs's Foxglove messages.
"use strict";
const fs = require("fs");
const path = require("path");
const schemas = require("@foxglove/schemas/jsonschema");
const version = require("@foxglove/schemas/package.json").version;
const out = path.join(__dirname, "jsonschema");
fs.mkdirSync(out, { recursive: true });
for (const [name, schema] of Object.entries(schemas)) {
  fs.writeFileSync(path.join(out, `${name}.json`), JSON.stringify(schema, null, 1));
}
fs.writeFileSync(path.join(out, "VERSION"), `${version}\n`);
console.log(`@foxglove/schemas ${version}: ${Object.keys(schemas).length} schemas in ${out}`);
