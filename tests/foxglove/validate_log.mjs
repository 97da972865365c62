// node validate_log.mjs FILE.mcap [--dump TOPIC OUT.jsonl]...
// Reads FILE with @mcap/core (indexed reader, every chunk's CRC checked), decodes every
// message of a foxglove.* channel with Foxglove's published protobuf schemas and validates
// it against the published JSON Schema; JSON channels against their own JSON Schema.
// Prints one JSON summary; exit code 1 when any message is invalid.
import { open } from "node:fs/promises";
import { writeFileSync } from "node:fs";

import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";

import { checkJsonSchema, checkPublished, decodePublished } from "./published.mjs";

const [file, ...rest] = process.argv.slice(2);
const dumps = new Map();
for (let i = 0; i < rest.length; i += 3) {
  if (rest[i] === "--dump") dumps.set(rest[i + 1], { path: rest[i + 2], lines: [] });
}
const handle = await open(file, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, size) => {
    const buf = new Uint8Array(Number(size));
    await handle.read(buf, 0, Number(size), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: await loadDecompressHandlers(),
});
const channels = {};
for (const ch of reader.channelsById.values()) {
  const schema = reader.schemasById.get(ch.schemaId);
  channels[ch.id] = {
    topic: ch.topic,
    message_encoding: ch.messageEncoding,
    schema: schema?.name ?? "",
    schema_encoding: schema?.encoding ?? "",
    schemaText: schema ? new TextDecoder().decode(schema.data) : "",
    count: 0,
    invalid: 0,
  };
}
const errors = [];
let total = 0;
for await (const msg of reader.readMessages({ validateCrcs: true })) {
  total += 1;
  const ch = channels[msg.channelId];
  ch.count += 1;
  let json;
  let err = "";
  try {
    if (ch.message_encoding === "protobuf" && ch.schema_encoding === "protobuf") {
      json = decodePublished(ch.schema, msg.data);
      err = checkPublished(ch.schema, json);
    } else if (ch.message_encoding === "json" && ch.schema_encoding === "jsonschema") {
      json = JSON.parse(new TextDecoder().decode(msg.data));
      err = checkJsonSchema(ch.schemaText, json);
    } else {
      err = `unexpected encoding ${ch.message_encoding}/${ch.schema_encoding}`;
    }
  } catch (e) {
    err = String(e);
  }
  if (err) {
    ch.invalid += 1;
    if (errors.length < 20) errors.push({ topic: ch.topic, schema: ch.schema, error: err });
  }
  const dump = dumps.get(ch.topic);
  if (dump && json) dump.lines.push(JSON.stringify({ log_time: Number(msg.logTime), message: json }));
}
await handle.close();
for (const d of dumps.values()) writeFileSync(d.path, d.lines.join("\n") + (d.lines.length ? "\n" : ""));
const out = Object.values(channels).map(({ schemaText, ...c }) => c);
console.log(JSON.stringify({ messages: total, channels: out, errors }));
process.exit(errors.length ? 1 : 0);
