// An independent reader and writer of rosbag2 MCAP files for reachcast's tests, built only on
// Foxglove's own libraries (@mcap/core, @foxglove/rosmsg, @foxglove/rosmsg2-serialization,
// @foxglove/wasm-lz4, @foxglove/wasm-zstd; versions pinned by package-lock.json).
//
//   node oracle.js read FILE.mcap
//     Reads FILE with McapIndexedReader (summary and chunk CRCs checked) and once more with
//     McapStreamReader (every record of the file parsed in order, CRCs checked), decodes every
//     message with a MessageReader built from the file's own ros2msg schema, re-encodes it
//     with Foxglove's MessageWriter and compares the bytes. Prints one JSON object: header,
//     statistics, per topic the schema, counts, first and last log time, the number of
//     messages whose re-encoding is byte-identical, and the first message decoded.
//   node oracle.js rewrite IN.mcap OUT.mcap [lz4|zstd|none]
//     Decodes every message of IN and writes it, re-encoded by Foxglove's MessageWriter, into
//     a new MCAP file written by Foxglove's McapWriter (its own chunking, compression and
//     indexes), with the same topics, schemas, log and publish times.
"use strict";
const fs = require("fs");
const { McapIndexedReader, McapStreamReader, McapWriter } = require("@mcap/core");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader, MessageWriter } = require("@foxglove/rosmsg2-serialization");
const lz4 = require("@foxglove/wasm-lz4");
const zstd = require("@foxglove/wasm-zstd");

const decompressHandlers = {
  lz4: (buffer, size) => lz4(buffer, Number(size)),
  zstd: (buffer, size) => zstd.decompress(buffer, Number(size)),
};

function readable(path) {
  const fd = fs.openSync(path, "r");
  const size = BigInt(fs.fstatSync(fd).size);
  return {
    size: async () => size,
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      fs.readSync(fd, buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
}

// JSON for decoded messages: typed arrays as plain arrays (long byte arrays as their length
// and first bytes), bigints as strings.
function plain(v) {
  if (typeof v === "bigint") return v.toString();
  if (ArrayBuffer.isView(v)) {
    const a = Array.from(v);
    return v instanceof Uint8Array && a.length > 16 ? { bytes: a.length, head: a.slice(0, 16) } : a;
  }
  if (Array.isArray(v)) return v.map(plain);
  if (v && typeof v === "object") {
    const o = {};
    for (const k of Object.keys(v)) o[k] = plain(v[k]);
    return o;
  }
  return v;
}

function codecs(schema) {
  const text = new TextDecoder().decode(schema.data);
  const defs = parse(text, { ros2: true });
  return { reader: new MessageReader(defs), writer: new MessageWriter(defs) };
}

function sameBytes(a, b) {
  if (a.length !== b.length) return false;
  for (let i = 0; i < a.length; ++i) if (a[i] !== b[i]) return false;
  return true;
}

async function read(path) {
  await lz4.isLoaded;
  await zstd.isLoaded;
  const reader = await McapIndexedReader.Initialize({ readable: readable(path), decompressHandlers });
  const bySchema = new Map();
  const topics = {};
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    if (!bySchema.has(ch.schemaId)) bySchema.set(ch.schemaId, codecs(schema));
    topics[ch.topic] = {
      type: schema.name,
      schema_encoding: schema.encoding,
      message_encoding: ch.messageEncoding,
      metadata: Object.fromEntries(ch.metadata),
      count: 0,
      reencoded_identical: 0,
    };
  }
  let previous = -1n;
  let ordered = true;
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const ch = reader.channelsById.get(m.channelId);
    const { reader: r, writer: w } = bySchema.get(ch.schemaId);
    const decoded = r.readMessage(m.data);
    const again = w.writeMessage(decoded);
    const t = topics[ch.topic];
    if (t.count === 0) {
      t.first_log_time = m.logTime.toString();
      t.first = plain(decoded);
    }
    t.last_log_time = m.logTime.toString();
    t.count += 1;
    if (sameBytes(again, m.data)) t.reencoded_identical += 1;
    if (m.logTime < previous) ordered = false;
    previous = m.logTime;
  }
  // The whole file once more, record by record, as a streaming reader sees it.
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(fs.readFileSync(path));
  const records = {};
  let streamed = 0;
  for (let rec; (rec = stream.nextRecord()); ) {
    records[rec.type] = (records[rec.type] || 0) + 1;
    if (rec.type === "Message") streamed += 1;
  }
  if (!stream.done()) throw new Error("the stream reader did not reach the end of the file");
  const st = reader.statistics;
  console.log(
    JSON.stringify({
      profile: reader.header.profile,
      library: reader.header.library,
      statistics: st && {
        message_count: st.messageCount.toString(),
        channel_count: st.channelCount,
        schema_count: st.schemaCount,
        chunk_count: st.chunkCount,
        message_start_time: st.messageStartTime.toString(),
        message_end_time: st.messageEndTime.toString(),
      },
      chunk_indexes: reader.chunkIndexes.length,
      data_section_crc: reader.dataSectionCrc ?? 0,
      in_log_time_order: ordered,
      streamed_messages: streamed,
      records,
      topics,
    }),
  );
}

async function rewrite(inPath, outPath, compression) {
  await lz4.isLoaded;
  await zstd.isLoaded;
  const reader = await McapIndexedReader.Initialize({ readable: readable(inPath), decompressHandlers });
  const fd = fs.openSync(outPath, "w");
  let position = 0n;
  const writable = {
    position: () => position,
    write: async (buffer) => {
      fs.writeSync(fd, buffer);
      position += BigInt(buffer.byteLength);
    },
  };
  const compressChunk =
    compression === "zstd"
      ? (data) => ({ compression: "zstd", compressedData: zstd.compress(data, 3) })
      : undefined;  // @foxglove/wasm-lz4 decompresses only: "lz4" is read, not written, here
  const writer = new McapWriter({ writable, chunkSize: 256 * 1024, compressChunk });
  await writer.start({ profile: reader.header.profile, library: "foxglove mcap oracle" });
  const schemaIds = new Map();
  const channelIds = new Map();
  const coders = new Map();
  for (const [id, schema] of reader.schemasById) {
    schemaIds.set(id, await writer.registerSchema({ name: schema.name, encoding: schema.encoding, data: schema.data }));
    coders.set(id, codecs(schema));
  }
  for (const [id, ch] of reader.channelsById) {
    channelIds.set(
      id,
      await writer.registerChannel({
        topic: ch.topic,
        schemaId: schemaIds.get(ch.schemaId),
        messageEncoding: ch.messageEncoding,
        metadata: ch.metadata,
      }),
    );
  }
  let n = 0;
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const ch = reader.channelsById.get(m.channelId);
    const { reader: r, writer: w } = coders.get(ch.schemaId);
    await writer.addMessage({
      channelId: channelIds.get(m.channelId),
      sequence: n,
      logTime: m.logTime,
      publishTime: m.publishTime,
      data: w.writeMessage(r.readMessage(m.data)),
    });
    n += 1;
  }
  await writer.end();
  fs.closeSync(fd);
  console.log(JSON.stringify({ written: n, compression: compression || "none" }));
}

const [cmd, a, b, c] = process.argv.slice(2);
const job = cmd === "read" ? read(a) : cmd === "rewrite" ? rewrite(a, b, c) : null;
if (!job) {
  console.error("usage: node oracle.js read FILE | rewrite IN OUT [zstd|none]");
  process.exit(2);
}
job.catch((e) => {
  console.error(`oracle: ${e && e.stack ? e.stack : e}`);
  process.exit(1);
});
