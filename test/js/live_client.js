// A live view's client as Lichtblick connects (packages/suite-base/src/players/
// FoxgloveWebSocketPlayer): @foxglove/ws-protocol's FoxgloveClient over a `ws` WebSocket
// that asks for FoxgloveClient.SUPPORTED_SUBPROTOCOL (foxglove.websocket.v1). It subscribes
// to the topics asked for, decodes each message's CDR with @foxglove/rosmsg2-serialization
// from the schema the server advertised, runs the layout's user scripts on them (given a
// layout: user_scripts.js) and prints, as JSON: the subprotocol, the server's info, every
// advertised channel, the client's errors, the messages decoded per topic (receiveTime in ns,
// as a string) and each script's diagnostics and outputs.
//
//   node live_client.js URL TOPIC[,TOPIC...] COUNT [LAYOUT.json] [TIMEOUT_S]
//
// It connects again until the server answers (it may not listen yet), and ends once the first
// topic has COUNT messages and every other at least one (exit 0), or when the server closes
// the connection or TIMEOUT_S has passed (exit 1 if short of them), printing what it had.
'use strict';
const fs = require('fs');
const { FoxgloveClient } = require('@foxglove/ws-protocol');
const { parse } = require('@foxglove/rosmsg');
const { MessageReader } = require('@foxglove/rosmsg2-serialization');
const WebSocket = require('ws');
const { userScripts } = require('./user_scripts');

function plain(value) {
  if (typeof value === 'bigint') return value.toString();
  if (ArrayBuffer.isView(value)) return Array.from(value);
  if (Array.isArray(value)) return value.map(plain);
  if (value && typeof value === 'object') {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = plain(v);
    return out;
  }
  return value;
}

function main([url, topicList, countText, layoutPath, timeoutText]) {
  const wanted = topicList.split(',');
  const count = Number(countText);
  const layout = layoutPath ? JSON.parse(fs.readFileSync(layoutPath, 'utf8')) : { userNodes: {} };
  const result = { subprotocol: null, serverInfo: null, channels: {}, errors: [], messages: {},
                   scripts: {} };
  const subscribed = new Map();       // subscription id -> {topic, reader}
  const datatypes = new Map();
  let scripts;
  let client;
  let done = false;

  function finish(code) {
    if (done) return;
    done = true;
    if (client) client.close();
    // (a pipe takes the output asynchronously: exit once it has all of it)
    process.stdout.write(JSON.stringify(result), () => process.exit(code));
  }
  setTimeout(() => finish(1), Number(timeoutText ?? 60) * 1000);

  function complete() {
    const got = (topic) => (result.messages[topic] ?? []).length;
    return got(wanted[0]) >= count && wanted.every((topic) => got(topic) > 0);
  }

  function scriptsFor() {
    // compiled once every input of the scripts is advertised, with the data source's types
    if (scripts === undefined && wanted.every((t) => result.channels[t])) {
      const topics = Object.entries(result.channels).map(([name, c]) => (
        { name, schemaName: c.schemaName }));
      scripts = userScripts(layout, topics, datatypes);
      for (const s of scripts) {
        result.scripts[s.output] = { name: s.name, diagnostics: s.diagnostics, messages: [] };
      }
    }
    return scripts ?? [];
  }

  function connect() {
    const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
    let opened = false;
    // before the open: the server is not up yet (or refused the handshake)
    ws.on('error', (error) => { result.connectError = String(error); });
    // closed before it opened: again; after: the server stopped, and so does the client
    ws.on('close', () => {
      if (opened) finish(complete() ? 0 : 1);
      else if (!done) setTimeout(connect, 200);
    });
    ws.on('open', () => { opened = true; result.subprotocol = ws.protocol; });
    client = new FoxgloveClient({ ws });
    client.on('error', (error) => { if (opened) result.errors.push(String(error)); });
    client.on('serverInfo', (info) => { result.serverInfo = info; });
    client.on('advertise', (channels) => {
      for (const channel of channels) {
        result.channels[channel.topic] = { encoding: channel.encoding,
          schemaName: channel.schemaName, schemaEncoding: channel.schemaEncoding };
        if (!wanted.includes(channel.topic)) continue;
        const definitions = parse(channel.schema, { ros2: true });
        datatypes.set(channel.schemaName, definitions[0].definitions);
        for (const d of definitions.slice(1)) datatypes.set(d.name, d.definitions);
        const id = client.subscribe(channel.id);
        subscribed.set(id, { topic: channel.topic, reader: new MessageReader(definitions) });
      }
    });
    client.on('message', ({ subscriptionId, timestamp, data }) => {
      const sub = subscribed.get(subscriptionId);
      if (!sub || done) return;
      let message;
      try {
        message = sub.reader.readMessage(new Uint8Array(data.buffer, data.byteOffset,
                                                        data.byteLength));
      } catch (error) {
        result.errors.push(`${sub.topic}: ${error}`);
        return;
      }
      const receiveTime = { sec: Number(timestamp / 1000000000n),
                            nsec: Number(timestamp % 1000000000n) };
      (result.messages[sub.topic] ??= []).push({ receiveTime: timestamp.toString(),
                                                 message: plain(message) });
      for (const s of scriptsFor()) {
        if (!s.process || !s.inputs.includes(sub.topic)) continue;
        const out = s.process({ topic: sub.topic, receiveTime, message }, {});
        if (out !== undefined) {
          result.scripts[s.output].messages.push({ receiveTime: timestamp.toString(),
                                                   message: plain(out) });
        }
      }
      if (complete()) finish(0);
    });
  }
  connect();
}

main(process.argv.slice(2));
