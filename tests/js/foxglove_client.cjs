// A third-party client of `rgw view`: Foxglove's own @foxglove/ws-protocol client (npm)
// over the `ws` WebSocket. Usage: node foxglove_client.cjs URL COUNT TOPIC...
// Prints one JSON line per event: the advertised channels, then up to COUNT decoded
// messages per topic (JSON channels decoded; others reported by size), then "done".
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [url, countArg, ...topics] = process.argv.slice(2);
const count = Number(countArg);
const ws = new WebSocket(url, ["foxglove.sdk.v1", "foxglove.websocket.v1"]);
const client = new FoxgloveClient({ ws });
const byId = new Map(); // subscription id -> channel
const got = new Map(topics.map((t) => [t, 0]));
const decoder = new TextDecoder();
const out = (obj) => process.stdout.write(JSON.stringify(obj) + "\n");
// FOXGLOVE_CLIENT_TIMEOUT_S: how long to wait for them all (a caller that first makes
// the robot do something, as a navigation goal, gives it longer than the 20 s default)
const limitS = Number(process.env.FOXGLOVE_CLIENT_TIMEOUT_S || 20);
const timer = setTimeout(() => { out({ timeout: true }); process.exit(2); }, limitS * 1000);

client.on("error", (e) => { out({ error: String(e) }); process.exit(3); });
client.on("advertise", (channels) => {
  out({ advertised: channels.map((c) => ({ topic: c.topic, schemaName: c.schemaName, encoding: c.encoding })) });
  for (const c of channels) {
    if (got.has(c.topic)) byId.set(client.subscribe(c.id), c);
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const c = byId.get(subscriptionId);
  if (!c || got.get(c.topic) >= count) return;
  got.set(c.topic, got.get(c.topic) + 1);
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  const message = c.encoding === "json" ? JSON.parse(decoder.decode(bytes)) : { bytes: bytes.length };
  out({ topic: c.topic, schemaName: c.schemaName, timestamp: timestamp.toString(), message });
  if ([...got.values()].every((n) => n >= count)) {
    clearTimeout(timer);
    out({ done: true });
    client.close();
    process.exit(0);
  }
});
