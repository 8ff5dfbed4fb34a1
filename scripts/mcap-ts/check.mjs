// Reads one MCAP file with the official TypeScript implementation (@mcap/core, @mcap/support's decompressors):
// every record streamed with CRCs validated, then the indexed reader (chunk and message indexes, as Foxglove reads
// it); the summary's statistics are checked against the records. Prints a JSON report; exit 1 on any mismatch.
import { readFile, open } from "node:fs/promises";
import { McapStreamReader, McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";

const path = process.argv[2];
if (!path) {
  console.error("usage: node check.mjs FILE.mcap");
  process.exit(2);
}
const decompressHandlers = await loadDecompressHandlers();
const problems = [];

// 1. Stream every record, CRCs validated (chunk CRCs; the data-section CRC when written).
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(new Uint8Array(await readFile(path)));
const counts = new Map();
const schemas = new Map();
const channels = new Map();
let messages = 0, chunksSeen = 0, statistics, footer = false, first, last, prevLog;
let outOfOrder = 0;
for (let rec; (rec = stream.nextRecord()); ) {
  switch (rec.type) {
    case "Schema": schemas.set(rec.id, rec); break;
    case "Channel": channels.set(rec.id, rec); break;
    case "Message": {
      messages++;
      counts.set(rec.channelId, (counts.get(rec.channelId) ?? 0) + 1);
      if (first === undefined || rec.logTime < first) first = rec.logTime;
      if (last === undefined || rec.logTime > last) last = rec.logTime;
      if (prevLog !== undefined && rec.logTime < prevLog) outOfOrder++;
      prevLog = rec.logTime;
      const ch = channels.get(rec.channelId);
      if (!ch) problems.push(`message on unknown channel ${rec.channelId}`);
      else if (ch.messageEncoding === "json") JSON.parse(new TextDecoder().decode(rec.data));
      break;
    }
    case "Statistics": statistics = rec; break;
    case "Footer": footer = true; break;
    default: break;
  }
}
if (!stream.done()) problems.push("the stream reader did not reach the end of the file");
if (!footer) problems.push("no footer");
if (outOfOrder) problems.push(`${outOfOrder} messages with log_time going back`);

// 2. The indexed reader (what Foxglove uses), CRCs validated, all messages in log-time order.
const fh = await open(path, "r");
const size = (await fh.stat()).size;
const readable = {
  size: async () => BigInt(size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await fh.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const indexed = await McapIndexedReader.Initialize({ readable, decompressHandlers });
chunksSeen = indexed.chunkIndexes.length;
let indexedMessages = 0;
for await (const _m of indexed.readMessages({ validateCrcs: true })) indexedMessages++;
await fh.close();
if (indexedMessages !== messages) problems.push(`indexed reader: ${indexedMessages} messages, stream: ${messages}`);

// 3. The summary's statistics against the records.
const stats = indexed.statistics ?? statistics;
if (!stats) problems.push("no statistics record");
else {
  if (stats.messageCount !== BigInt(messages)) problems.push(`statistics.messageCount ${stats.messageCount} != ${messages}`);
  if (stats.channelCount !== channels.size) problems.push(`statistics.channelCount ${stats.channelCount} != ${channels.size}`);
  if (stats.schemaCount !== schemas.size) problems.push(`statistics.schemaCount ${stats.schemaCount} != ${schemas.size}`);
  if (stats.chunkCount !== chunksSeen) problems.push(`statistics.chunkCount ${stats.chunkCount} != ${chunksSeen} chunk indexes`);
  if (messages && stats.messageStartTime !== first) problems.push(`statistics.messageStartTime ${stats.messageStartTime} != ${first}`);
  if (messages && stats.messageEndTime !== last) problems.push(`statistics.messageEndTime ${stats.messageEndTime} != ${last}`);
  for (const [id, ch] of channels) {
    const want = BigInt(counts.get(id) ?? 0);
    const got = stats.channelMessageCounts.get(id) ?? 0n;
    if (want !== got) problems.push(`statistics: ${ch.topic} ${got} != ${want}`);
  }
}
const byTopic = {};
for (const [id, ch] of channels) byTopic[ch.topic] = counts.get(id) ?? 0;
console.log(JSON.stringify({ file: path, messages, chunks: chunksSeen, channels: channels.size,
                             schemas: schemas.size, topics: byTopic, problems }));
process.exit(problems.length ? 1 : 0);
