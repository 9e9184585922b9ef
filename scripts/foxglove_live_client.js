#!/usr/bin/env node
// Watch a flockd live view with Foxglove's own WebSocket protocol client.
//
// Usage: NODE_PATH=<dir with @foxglove/ws-protocol, ws and protobufjs> \
//          node foxglove_live_client.js ws://127.0.0.1:8765 OUT.jsonl COUNT TIMEOUT_S TOPIC...
//
// Connects with the `foxglove.websocket.v1` subprotocol (FoxgloveClient from the npm package
// @foxglove/ws-protocol over the `ws` package), subscribes to each TOPIC as soon as it is
// advertised, and writes every message received as one JSON line to OUT.jsonl:
//   {"topic", "schemaName", "encoding", "schemaEncoding", "schema", "logTimeNs", "message",
//    "dataHex"}
// (`schema` is the advertised schema; `message` the payload parsed as JSON on `json`
// channels, or decoded with protobufjs from the advertised base64 FileDescriptorSet on
// `protobuf` channels, with defaults, 64-bit integers and enums as numbers; `dataHex` the
// payload's bytes). Stops once
// every TOPIC has COUNT messages, then prints a JSON summary on the last stdout line:
//   {"server": name, "advertised": [topics], "received": {topic: n}, "statuses": [...]}.
// Exits 1 when TIMEOUT_S passes first, the connection fails, or a payload does not decode.
"use strict";

const fs = require("fs");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const protobuf = require("protobufjs");
require("protobufjs/ext/descriptor");

/// The decoder of a channel's messages: JSON, or protobuf with the advertised descriptors.
function decoderFor(channel) {
  if (channel.encoding === "json") {
    return (bytes) => JSON.parse(new TextDecoder().decode(bytes));
  }
  if (channel.encoding === "protobuf" && channel.schemaEncoding === "protobuf") {
    const set = protobuf.descriptor.FileDescriptorSet.decode(Buffer.from(channel.schema, "base64"));
    const type = protobuf.Root.fromDescriptor(set).lookupType(channel.schemaName);
    return (bytes) =>
      type.toObject(type.decode(bytes), { longs: Number, enums: Number, defaults: true });
  }
  throw new Error(`unknown encoding ${channel.encoding}/${channel.schemaEncoding}`);
}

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
  const decoders = new Map(); // channel id -> decoder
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
        try {
          decoders.set(c.id, decoderFor(c));
        } catch (e) {
          finish(1, `${c.topic}: ${e.message}`);
          return;
        }
        bySubscription.set(client.subscribe(c.id), c);
      }
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const c = bySubscription.get(subscriptionId);
    if (!c || done) return;
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    let message;
    try {
      message = decoders.get(c.id)(bytes);
    } catch (e) {
      finish(1, `${c.topic}: payload does not decode as ${c.encoding}: ${e.message}`);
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
        dataHex: Buffer.from(bytes).toString("hex"),
      }) + "\n",
    );
    received[c.topic] += 1;
    if (topics.every((t) => received[t] >= wanted)) finish(0);
  });
}

main();
