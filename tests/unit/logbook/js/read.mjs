// Reads a cellctl logbook with @mcap/core (Foxglove's own MCAP reader) and prints a JSON summary:
//   node read.mjs FILE.mcap          indexed reader (summary, chunk indexes, messages, CRCs)
//   node read.mjs --stream FILE      streaming reader (what a truncated file still offers)
import { readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";

const decompressHandlers = { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) };

function count(map, key) {
  map[key] = (map[key] ?? 0) + 1;
}

async function indexed(path) {
  const bytes = new Uint8Array(await readFile(path));
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const topics = {};
  const schemas = {};
  for (const ch of reader.channelsById.values()) {
    const schema = reader.schemasById.get(ch.schemaId);
    schemas[ch.topic] = [schema?.name, schema?.encoding, ch.messageEncoding];
  }
  const topicOf = (id) => reader.channelsById.get(id).topic;
  let first = null;
  let last = null;
  let ordered = true;
  for await (const msg of reader.readMessages({ validateCrcs: true })) {
    count(topics, topicOf(msg.channelId));
    if (last !== null && msg.logTime < last) ordered = false;
    if (first === null) first = msg.logTime;
    last = msg.logTime;
  }
  const metadata = [];
  for await (const m of reader.readMetadata()) metadata.push(m.name);
  return {
    chunks: reader.chunkIndexes.length,
    messageCount: Number(reader.statistics.messageCount),
    topics,
    schemas,
    metadata,
    logTimeOrdered: ordered,
    firstLogTime: String(first),
    lastLogTime: String(last),
  };
}

async function stream(path) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(new Uint8Array(await readFile(path)));
  const topics = {};
  const channels = new Map();
  let error = null;
  try {
    for (let rec; (rec = reader.nextRecord()); ) {
      if (rec.type === "Channel") channels.set(rec.id, rec.topic);
      if (rec.type === "Message") count(topics, channels.get(rec.channelId));
    }
  } catch (e) {
    error = String(e);
  }
  return { topics, done: reader.done(), error };
}

const args = process.argv.slice(2);
const result = args[0] === "--stream" ? await stream(args[1]) : await indexed(args[0]);
console.log(JSON.stringify(result));
