// node view_client.mjs ws://HOST:PORT --seconds S [--subscribe all|T1,T2] [--goal TOPIC JSON]
//                      [--garbage] [--stall]
// An independent client of Foxglove's WebSocket protocol (@foxglove/ws-protocol): prints one
// JSON line per event: serverInfo, advertise (every channel with its schema name), status,
// message (decoded with Foxglove's published schemas and validated, images summarized, with
// the receive time in ms since the epoch), close; and a final summary line.
import pkg from "@foxglove/ws-protocol";
import WebSocket from "ws";

import { checkJsonSchema, checkPublished, decodePublished } from "./published.mjs";

const { FoxgloveClient } = pkg;
const argv = process.argv.slice(2);
const url = argv[0];
const opt = (name, dflt) => {
  const i = argv.indexOf(name);
  return i < 0 ? dflt : argv[i + 1];
};
const seconds = Number(opt("--seconds", "5"));
const subscribe = opt("--subscribe", "all");
const goalIndex = argv.indexOf("--goal");
const garbage = argv.includes("--garbage");
const stall = argv.includes("--stall");
const now = () => performance.timeOrigin + performance.now();
const print = (obj) => process.stdout.write(JSON.stringify(obj) + "\n");

const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // channel id -> channel
const subs = new Map(); // subscription id -> channel
const counts = {};
const invalid = {};
let closed = false;

client.on("serverInfo", (info) => print({ event: "serverInfo", info }));
client.on("status", (s) => print({ event: "status", level: s.level, message: s.message }));
client.on("error", (e) => print({ event: "error", message: String(e) }));
client.on("close", () => {
  closed = true;
  print({ event: "close" });
});
client.on("advertise", (list) => {
  print({
    event: "advertise",
    channels: list.map((c) => ({
      id: c.id, topic: c.topic, encoding: c.encoding, schemaName: c.schemaName,
      schemaEncoding: c.schemaEncoding,
    })),
  });
  for (const c of list) {
    channels.set(c.id, c);
    if (subscribe === "all" || subscribe.split(",").includes(c.topic)) {
      subs.set(client.subscribe(c.id), c);
    }
  }
  if (stall) ws._socket.pause(); // stop reading: the server's queue for us fills up
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const c = subs.get(subscriptionId);
  if (!c) return;
  const t = now();
  counts[c.topic] = (counts[c.topic] ?? 0) + 1;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  let msg;
  let err = "";
  try {
    if (c.encoding === "protobuf") {
      msg = decodePublished(c.schemaName, bytes);
      err = checkPublished(c.schemaName, msg);
    } else {
      msg = JSON.parse(new TextDecoder().decode(bytes));
      err = checkJsonSchema(c.schema, msg);
    }
  } catch (e) {
    err = String(e);
  }
  if (err) invalid[c.topic] = (invalid[c.topic] ?? 0) + 1;
  if (msg && typeof msg.data === "string" && msg.data.length > 64) {
    const head = Buffer.from(msg.data.slice(0, 8), "base64");
    msg.data = { base64_length: msg.data.length, jpeg: head[0] === 0xff && head[1] === 0xd8 };
  }
  print({ event: "message", topic: c.topic, schema: c.schemaName, log_time: Number(timestamp), t_recv_ms: t, error: err, message: msg });
});

function sendGarbage() {
  ws.send("this is not JSON {");
  ws.send(JSON.stringify({ op: "no-such-operation" }));
  ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 7, channelId: 999999 }] }));
  ws.send(new Uint8Array([0xff, 0x00, 0x13, 0x37]));
  // clientMessageData (opcode 1) on a channel this client never advertised.
  ws.send(new Uint8Array([0x01, 0x42, 0x42, 0x00, 0x00, 0x7b, 0x7d]));
  const id = client.advertise({ topic: "/no/such/topic", encoding: "json", schemaName: "x" });
  client.sendMessage(id, new TextEncoder().encode('{"x": 1, "y": 2}'));
  print({ event: "garbage_sent" });
}

ws.on("open", () => {
  if (goalIndex >= 0) {
    const topic = argv[goalIndex + 1];
    const body = argv[goalIndex + 2];
    setTimeout(() => {
      const id = client.advertise({ topic, encoding: "json", schemaName: "geometry_msgs/PointStamped" });
      client.sendMessage(id, new TextEncoder().encode(body));
      print({ event: "goal_sent", topic, body });
    }, 300);
  }
  if (garbage) setTimeout(sendGarbage, 300);
});

setTimeout(() => {
  print({ event: "summary", counts, invalid, closed });
  process.exit(0);
}, seconds * 1000);
