// Node side of tests/test_web_jatos.py's result-size test and benchmarks/bench_web_results.py:
// a whole session's JATOS result data as the page appends it (study.js's lines), its
// presentations' frame intervals encoded by page.js's own encodeIntervals (the page's
// modules imported as they are), from rAF
// timestamps made here: a vsync grid at `hz`, each stamp off by Gaussian jitter and
// coarsened to the browser's timer resolution, a share of refreshes missed. Prints JSON:
// the data's bytes, the bytes the same intervals took as a JSON list of milliseconds, and
// a few presentations' intervals with their encoding, for Python to decode.
import fs from "node:fs";
import path from "node:path";
import { pathToFileURL } from "node:url";

globalThis.devicePixelRatio = 1;
const from = (name) => import(pathToFileURL(path.join(process.argv[2], name)).href);
const P = await from("page.js");
const { generator } = await from("study.js");  // mulberry32
const spec = JSON.parse(fs.readFileSync(process.argv[3], "utf8"));

function stamps(random, hz, durationS, jitterUs, quantumUs, missed) {
  const periodMs = 1000 / hz, out = [];
  const gauss = () => Math.sqrt(-2 * Math.log(1 - random())) * Math.cos(2 * Math.PI * random());
  for (let k = 0, t = 1000; t - 1000 <= durationS * 1000; k++) {
    t = 1000 + k * periodMs;
    if (k > 0 && random() < missed) continue;  // a refresh missed: the next interval is two
    const jittered = t + gauss() * jitterUs / 1000;
    out.push(Math.round(jittered * 1000 / quantumUs) * quantumUs / 1000);
  }
  return out;
}

function line(kind, body) {  // study.js's JatosStudy.append
  return JSON.stringify({ clapview: spec.record_format, protocol: spec.protocol,
                          participant: "P000001", kind, body,
                          at: new Date(0).toISOString() }) + "\n";
}

async function session(deflate) {
  const random = generator(spec.seed);
  if (!deflate) globalThis.CompressionStream = undefined;
  let bytes = Buffer.byteLength(line("start", { protocol_source: spec.source, seed: 1, row: 0,
                                                plan: spec.plan, study_result: 1 }));
  let before = bytes;
  const samples = [];
  const sheet = Object.fromEntries(Array.from({ length: 19 }, (_, i) => [String(i + 1), -2]));
  for (let trial = 0; trial < spec.presentations; trial++) {
    const times = new P.FrameTimes(spec.drop_threshold);
    for (const stamp of stamps(random, spec.hz, spec.duration_s, spec.jitter_us,
                               spec.quantum_us, spec.missed)) times.add(stamp);
    const timing = times.summary();
    const body = { trial, frames: timing.frames, dropped_frames: timing.dropped_frames,
                   width: 1920, height: 1080,
                   device_pixel_ratio: 1, hidden: false };
    const intervals = await P.encodeIntervals(times.intervalsUs());
    bytes += Buffer.byteLength(line("presentation", { ...body, intervals }));
    // as the page sent them before: the rAF intervals, milliseconds, as JSON numbers
    const ms = times.stamps.slice(1).map((t, i) => t - times.stamps[i]);
    before += Buffer.byteLength(line("presentation", { ...body, intervals_ms: ms }));
    const rated = Buffer.byteLength(line("sheet", { trial, answers: sheet }));
    bytes += rated;
    before += rated;
    if (trial < 2) samples.push({ intervals_us: times.intervalsUs(), intervals, ...body });
  }
  return { bytes, before, samples };
}

const deflated = await session(true);
const plain = await session(false);
process.stdout.write(JSON.stringify({ bytes: deflated.bytes, before: deflated.before,
                                      bytes_without_deflate: plain.bytes,
                                      samples: deflated.samples.concat(plain.samples) }));
