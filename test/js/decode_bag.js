// Reads an MCAP bag with Foxglove's own reader stack (@mcap/core, @foxglove/rosmsg,
// @foxglove/rosmsg2-serialization) and prints, as JSON: the profile, the metadata record
// names, per topic the schema, message count and the first message decoded.
'use strict';
const fs = require('fs/promises');
const { McapIndexedReader } = require('@mcap/core');
const { parse } = require('@foxglove/rosmsg');
const { MessageReader } = require('@foxglove/rosmsg2-serialization');
const zstd = require('@foxglove/wasm-zstd');

class FileReadable {
  constructor(handle, size) { this.handle = handle; this.bytes = size; }
  async size() { return BigInt(this.bytes); }
  async read(offset, length) {
    const buf = new Uint8Array(Number(length));
    await this.handle.read(buf, 0, Number(length), Number(offset));
    return buf;
  }
}

function plain(value) {
  if (typeof value === 'bigint') return Number(value);
  if (ArrayBuffer.isView(value)) return Array.from(value);
  if (Array.isArray(value)) return value.map(plain);
  if (value && typeof value === 'object') {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = plain(v);
    return out;
  }
  return value;
}

async function main(path) {
  await zstd.isLoaded;
  const handle = await fs.open(path, 'r');
  const { size } = await handle.stat();
  const reader = await McapIndexedReader.Initialize({
    readable: new FileReadable(handle, size),
    decompressHandlers: { zstd: (buf, n) => zstd.decompress(buf, Number(n)) },
  });
  const readers = new Map();
  const topics = {};
  for await (const message of reader.readMessages()) {
    const channel = reader.channelsById.get(message.channelId);
    let decoder = readers.get(channel.id);
    if (!decoder) {
      const schema = reader.schemasById.get(channel.schemaId);
      const text = new TextDecoder().decode(schema.data);
      decoder = new MessageReader(parse(text, { ros2: true }));
      readers.set(channel.id, decoder);
      topics[channel.topic] = { schema: schema.name, encoding: schema.encoding, count: 0 };
    }
    const decoded = decoder.readMessage(message.data);   // throws on any mismatch
    const entry = topics[channel.topic];
    if (entry.count === 0) entry.first = plain(decoded);
    entry.count += 1;
  }
  const metadata = [];
  for await (const record of reader.readMetadata()) metadata.push(record.name);
  await handle.close();
  process.stdout.write(JSON.stringify({ profile: reader.header.profile, metadata, topics }));
}

main(process.argv[2]).catch((err) => { console.error(err); process.exit(1); });
