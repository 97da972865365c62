// Foxglove's published schemas (npm @foxglove/schemas), independent of the SDK that wrote
// the data: the protobuf definitions generated from them decode each message, and the
// decoded message must validate against the published JSON Schema of the same type.
import { createRequire } from "node:module";

import Ajv from "ajv";
import Ajv2020 from "ajv/dist/2020.js";
import protobuf from "protobufjs";

const require = createRequire(import.meta.url);
const internal = require("@foxglove/schemas/internal");
const jsonschemas = require("@foxglove/schemas/jsonschema");

const root = new protobuf.Root();
for (const file of ["google/protobuf/timestamp.proto", "google/protobuf/duration.proto"]) {
  root.addJSON(protobuf.common.get(file).nested);
}
for (const schema of Object.values(internal.foxgloveMessageSchemas)) {
  const enums = Object.values(internal.foxgloveEnumSchemas).filter(
    (e) => e.parentSchemaName === schema.name,
  );
  protobuf.parse(internal.generateProto(schema, enums), root, { keepCase: true });
}
root.resolveAll();

const ajv = new Ajv({ strict: false, allErrors: false });
const ajv2020 = new Ajv2020({ strict: false, allErrors: false });
const validators = new Map();

/** The published protobuf type of a schema name such as "foxglove.SceneUpdate". */
export function publishedType(schemaName) {
  const short = schemaName.replace(/^foxglove\./, "");
  if (!schemaName.startsWith("foxglove.") || !(short in internal.foxgloveMessageSchemas)) {
    return undefined;
  }
  return root.lookupType(schemaName);
}

// protobuf Timestamp/Duration {seconds, nanos} -> Foxglove's JSON {sec, nsec}, recursively.
function toJson(type, obj) {
  const out = {};
  for (const field of type.fieldsArray) {
    const v = obj[field.name];
    const rt = field.resolvedType;
    const conv = (x) => {
      if (rt instanceof protobuf.Type) {
        if (rt.fullName === ".google.protobuf.Timestamp" || rt.fullName === ".google.protobuf.Duration") {
          return { sec: Number(x.seconds ?? 0), nsec: Number(x.nanos ?? 0) };
        }
        return toJson(rt, x ?? {});
      }
      return x;
    };
    out[field.name] = field.repeated ? (v ?? []).map(conv) : v == null && rt instanceof protobuf.Type ? conv({}) : conv(v);
  }
  return out;
}

/** Decode protobuf bytes of schemaName with the published definition; returns the message
 * as Foxglove's JSON form (what the published JSON Schema describes). Throws when the
 * bytes do not decode. */
export function decodePublished(schemaName, bytes) {
  const type = publishedType(schemaName);
  if (!type) throw new Error(`${schemaName} is not one of Foxglove's published schemas`);
  const msg = type.decode(bytes);
  const obj = type.toObject(msg, { longs: Number, enums: Number, bytes: String, defaults: true, arrays: true });
  return toJson(type, obj);
}

/** Errors (a string) of a decoded message against the published JSON Schema, or "". */
export function checkPublished(schemaName, json) {
  const short = schemaName.replace(/^foxglove\./, "");
  let v = validators.get(schemaName);
  if (!v) {
    const schema = jsonschemas[short];
    if (!schema) return `no published JSON Schema for ${schemaName}`;
    v = ajv.compile(schema);
    validators.set(schemaName, v);
  }
  return v(json) ? "" : ajv.errorsText(v.errors);
}

/** Errors of a JSON message against its channel's own JSON Schema (text), or "". */
export function checkJsonSchema(schemaText, json) {
  let v = validators.get(schemaText);
  if (!v) {
    v = ajv2020.compile(JSON.parse(schemaText));
    validators.set(schemaText, v);
  }
  return v(json) ? "" : ajv2020.errorsText(v.errors);
}
