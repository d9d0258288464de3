// Node side of tests/test_web_model.py: the JavaScript model (the page's own module) at
// the times Python sampled, from the numbers the site's data carries, against Python's
// values; prints the largest absolute difference of each quantity.
import fs from "node:fs";
import path from "node:path";
import { pathToFileURL } from "node:url";

const model = await import(pathToFileURL(path.join(process.argv[2], "model.js")).href);
// Python writes its arrays as {shape, float64: base64 of the little-endian bytes}: read
// here as a Float64Array with its shape (exactly the numbers Python had); `row(a, k)` is
// a[k] of the first axis, flat.
const cases = JSON.parse(fs.readFileSync(process.argv[3], "utf8"), (key, value) => {
  if (value === null || typeof value !== "object" || !("float64" in value)) return value;
  const bytes = Buffer.from(value.float64, "base64");
  return { shape: value.shape,
           values: new Float64Array(bytes.buffer, bytes.byteOffset, bytes.length / 8) };
});
function row(array, k) {
  const size = array.shape.slice(1).reduce((a, b) => a * b, 1);
  return array.values.subarray(k * size, (k + 1) * size);
}
const worst = { wrists: 0, elbows: 0, wrist_joints: 0, hands: 0, capsules: 0,
                slab_centres: 0, claps: 0, onsets: 0, matrices: 0, pixels: 0 };
const note = (name, value) => { worst[name] = Math.max(worst[name], value); };
function gap(a, b) {  // the largest absolute difference of a nested array and a flat one
  const x = [a].flat(Infinity), y = ArrayBuffer.isView(b) ? b : [b].flat(Infinity);
  if (x.length !== y.length) throw new Error(`shapes differ: ${x.length} and ${y.length}`);
  let worst = 0;
  for (let i = 0; i < x.length; i++) worst = Math.max(worst, Math.abs(x[i] - y[i]));
  return worst;
}
// the model's and the scene's numbers as the site's data carries them (build.py)
const { model: figureModel, scene } = cases;
for (const c of cases.schedules) {
  const s = model.schedule(c.periods, c.amplitudes, c.motion);
  c.times.values.forEach((t, k) => {
    const at = model.at(s, t, figureModel, scene);
    note("wrists", gap(at.pose.wrists, row(c.wrists, k)));
    note("elbows", gap(at.pose.elbows, row(c.elbows, k)));
    note("wrist_joints", gap(at.pose.wristJoints, row(c.wrist_joints, k)));
    const hands = at.figure.slabs.slice(1, 3).map((h) => [h.centre, h.axes]);
    const capsules = at.figure.capsules.map((p) => [p.slice(0, 3), p.slice(4, 7)]);
    // Python's (frames, parts, 6): each part's start then end
    note("capsules", gap(capsules.map((p) => p.flat()), row(c.capsules, k)));
    note("slab_centres", gap(at.figure.slabs.map((p) => p.centre), row(c.slab_centres, k)));
    note("hands", gap(hands, row(c.hands, k)));
    note("claps", Math.abs(at.clap - c.claps.values[k]));
    note("onsets", Number(model.contactOnset(s, t, 1 / 75) !== (c.onsets.values[k] === 1)));
  });
}
for (const v of cases.views) {
  const m = model.cameraMatrices(scene.camera, v.width, v.height);
  note("matrices", Math.max(gap(m.toClip, v.to_clip), gap(m.toCamera, v.to_camera)));
  v.points.forEach((p, i) => {
    note("pixels", gap(model.project(m, p, v.width, v.height), v.pixels[i]));
  });
}
console.log(JSON.stringify(worst));
