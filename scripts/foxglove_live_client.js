#!/usr/bin/env node
// Watch a flockd live view with Foxglove's own WebSocket protocol client.
//
// Usage: NODE_PATH=<dir with @foxglove/ws-protocol and ws> \
//          node foxglove_live_client.js ws://127.0.0.1:8765 OUT.jsonl COUNT TIMEOUT_S TOPIC...
//
// Connects with the `foxglove.websocket.v1` subprotocol (FoxgloveClient from the npm package
// @foxglove/ws-protocol over the `ws` package), subscribes to each TOPIC as soon as it is
// advertised, and writes every message received as one JSON line to OUT.jsonl:
//   {"topic", "schemaName", "encoding", "schemaEncoding", "schema", "logTimeNs", "message"}
// (`message` is the payload parsed as JSON; `schema` the advertised schema text). Stops once
// every TOPIC has COUNT messages, then prints a JSON summary on the last stdout line:
//   {"server": name, "advertised": [topics], "received": {topic: n}, "statuses": [...]}.
// Exits 1 when TIMEOUT_S passes first, the connection fails, or a payload is not JSON.
"use strict";

const fs = require("fs");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

function main() {
  const [url, outPath, countText, timeoutText, ...topics] = process.argv.slice(2);
  const wanted = Number(countText);
  const timeoutS = Number(timeoutText);
  if (!url || !outPath || !(wanted > 0) || !(timeoutS > 0) || topics.length === 0) {
    console.error("usage: foxglove_live_client.js URL OUT.jsonl COUNT TIMEOUT_S TOPIC...");
    process.exit(2);
  }
  const out = fs.createWriteStream(outPath);
  const channels = new Map(); // channel id -> channel
  const bySubscription = new Map(); // subscription id -> channel
  const received = Object.fromEntries(topics.map((t) => [t, 0]));
  const statuses = [];
  let server = null;
  let done = false;

  const client = new FoxgloveClient({
    ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]),
  });
  const finish = (code, why) => {
    if (done) return;
    done = true;
    clearTimeout(timer);
    if (why) console.error(why);
    out.end(() => {
      console.log(
        JSON.stringify({
          server,
          advertised: [...channels.values()].map((c) => c.topic).sort(),
          received,
          statuses,
        }),
      );
      client.close();
      process.exit(code);
    });
  };
  const timer = setTimeout(() => {
    const missing = topics.filter((t) => received[t] < wanted);
    finish(1, `timed out after ${timeoutS} s; too few messages on ${missing.join(", ")}`);
  }, timeoutS * 1000);

  client.on("serverInfo", (info) => {
    server = info.name;
  });
  client.on("status", (s) => statuses.push(s));
  client.on("error", (e) => finish(1, `client error: ${e && e.message ? e.message : e}`));
  client.on("close", () => finish(1, "the server closed the connection"));
  client.on("advertise", (advertised) => {
    for (const c of advertised) {
      channels.set(c.id, c);
      if (topics.includes(c.topic)) {
        bySubscription.set(client.subscribe(c.id), c);
      }
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const c = bySubscription.get(subscriptionId);
    if (!c || done) return;
    const text = new TextDecoder().decode(
      new Uint8Array(data.buffer, data.byteOffset, data.byteLength),
    );
    let message;
    try {
      message = JSON.parse(text);
    } catch (e) {
      finish(1, `${c.topic}: payload is not JSON: ${e.message}`);
      return;
    }
    out.write(
      JSON.stringify({
        topic: c.topic,
        schemaName: c.schemaName,
        encoding: c.encoding,
        schemaEncoding: c.schemaEncoding,
        schema: c.schema,
        logTimeNs: timestamp.toString(),
        message,
      }) + "\n",
    );
    received[c.topic] += 1;
    if (topics.every((t) => received[t] >= wanted)) finish(0);
  });
}

main();
