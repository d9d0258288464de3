/* clapview's model in JavaScript: the clap schedule's wrists (paper eq. 1-4, or another
 * rhythmic motion's paths), the arms' two-bone IK, the head's turn, the figure's parts as
 * primitives and the camera, exactly as the Python
 * package computes them (clapview/model/, clapview/scene/scene.py; tests/test_web_model.py holds
 * the two together to 1e-9). Every number of the model comes from the build (clapview web
 * build, clapview/web/build.py): the body, the neck's placement and the IK's clamp
 * (`model`, its model_spec), the camera and colours (`scene`, its scene_spec), the motion,
 * and T(n) and A(n) from the shipped, checksummed series; nothing here draws or knows of a
 * page. An ES module: the page and the Node tests import it alike. */

export const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const norm = (a) => Math.sqrt(dot(a, a));
export const unit = (a) => scale(a, 1 / norm(a));
export const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                         a[0] * b[1] - a[1] * b[0]];

/** A schedule from T(n), A(n) and the motion they drive (rhythm.py's RhythmicMotion as
 * the build writes it, the paper's clap among them): its clap starts S(n) summed in
 * order, as numpy's cumsum. */
export function schedule(periods, amplitudes, motion) {
  const starts = new Float64Array(periods.length + 1);
  for (let n = 0; n < periods.length; n++) starts[n + 1] = starts[n] + periods[n];
  return { periods, amplitudes, starts, duration: starts[periods.length], motion };
}

/** The clap n with S(n) <= t < S(n+1) and t - S(n); looped past the last clap. */
export function clapAt(s, t) {
  const looped = ((t % s.duration) + s.duration) % s.duration;
  let low = 0, high = s.starts.length;  // searchsorted(starts, looped, side="right") - 1
  while (low < high) {
    const middle = (low + high) >> 1;
    if (s.starts[middle] <= looped) low = middle + 1; else high = middle;
  }
  const n = Math.min(Math.max(low - 1, 0), s.periods.length - 1);
  return [n, looped - s.starts[n]];
}

/** s(t_n) = A(n)/4 (sin(2 pi t_n / T(n) - pi/2) + 1), paper eq. 4. */
export function handGap(tInClap, period, amplitude) {
  return amplitude / 4 * (Math.sin(2 * Math.PI * tInClap / period - Math.PI / 2) + 1);
}

/** w(v) of a waveform (rhythm.waveform_value); `angle` 2 pi v in eq. 4's own form. */
export function waveform(name, v, strike, angle) {
  const turn = angle === null ? 2 * Math.PI * v : angle;
  if (name === "raised_sine") return (Math.sin(turn - Math.PI / 2) + 1) / 2;
  if (name === "sine") return Math.sin(turn);
  if (name === "beat") {
    return v < 1 - strike ? (1 - Math.cos(Math.PI * v / (1 - strike))) / 2
      : 1 - ((v - (1 - strike)) / strike) ** 2;
  }
  return 0;
}

/** scale * A * w(v) of a path (rhythm.Path.raw) at clap n, t_n into it: an effector
 * `phase` cycles behind is at cycle floor(n + u - phase). */
function raw(path, s, n, tInClap) {
  const period = s.periods[n];
  let cycle = n, v = tInClap / period, angle = 2 * Math.PI * tInClap / period;
  if (path.phase !== 0) {
    const position = n + tInClap / period - path.phase;
    cycle = Math.floor(position);
    v = position - cycle;
    angle = null;
  }
  const count = s.amplitudes.length;
  const amplitude = s.amplitudes[((cycle % count) + count) % count];
  return (path.scale * amplitude) * waveform(path.waveform, v, path.strike, angle);
}
const displacement = (path, s, n, tInClap) => {
  const d = raw(path, s, n, tInClap);
  return path.hold === null ? d : Math.max(d, path.hold);
};

/** W_L, W_R at time t (each hand's origin + axis * d; the clap's paper eq. 1-3), the
 * head's turn in degrees (null: still), with the clap and its phase. */
export function wristsAt(s, t) {
  const [n, tInClap] = clapAt(s, t);
  const wrists = s.motion.hands.map((hand) =>
    add(hand.origin, scale(hand.path.axis, displacement(hand.path, s, n, tInClap))));
  const headDegrees = s.motion.head ? displacement(s.motion.head, s, n, tInClap) : null;
  return { clap: n, tInClap, wrists, headDegrees };
}

/** Whether t is the first frame of a palm contact (motion.contact_onsets): the first
 * hand held at its hold; for a motion without one, the first frame of a cycle. */
export function contactOnset(s, t, frameS) {
  const path = s.motion.hands[0].path;
  const before = t - frameS;
  if (path.hold === null) {
    return before < 0 || clapAt(s, t)[0] !== clapAt(s, Math.max(before, 0))[0];
  }
  const together = (time) => raw(path, s, ...clapAt(s, time)) <= path.hold;
  return together(t) && (before < 0 || !together(Math.max(before, 0)));
}

/** Elbow by analytic two-bone IK (Tolani, Goswami, Badler 2000), as body.two_bone_ik. */
export function twoBoneIk(shoulder, wrist, upper, lower, pole, epsilon) {
  const offset = sub(wrist, shoulder);
  let distance = norm(offset);
  const axis = scale(offset, 1 / distance);
  distance = Math.min(Math.max(distance, Math.abs(upper - lower) + epsilon),
                      upper + lower - epsilon);
  const along = (upper * upper - lower * lower + distance * distance) / (2 * distance);
  const radius = Math.sqrt(upper * upper - along * along);
  const perpendicular = unit(sub(pole, scale(axis, dot(pole, axis))));
  return add(add(shoulder, scale(axis, along)), scale(perpendicular, radius));
}

/** `point` turned by `degrees` about the line through `pivot` along the unit `axis`
 * (body.rotate, Rodrigues' formula). */
export function rotate(point, pivot, axis, degrees) {
  const theta = degrees * Math.PI / 180;
  const arm = sub(point, pivot);
  const along = scale(axis, dot(arm, axis));
  return add(add(add(pivot, along), scale(sub(arm, along), Math.cos(theta))),
             scale(cross(axis, arm), Math.sin(theta)));
}

/** The still neck's base and top and the head capsule's ends (body.neck_and_head_points). */
function neckAndHead(model) {
  const body = model.body, [baseX, baseY] = model.neck_base, [topX, topY] = model.neck_top;
  const neckBase = [baseX, body.neck_base_height + baseY, 0.0];
  const neckTop = [topX, body.neck_base_height + topY, 0.0];
  const headRadius = body.head_breadth / 2;
  const headY = neckTop[1] + headRadius + model.head_clearance;
  return [neckBase, neckTop, [topX - (body.head_length / 2 - headRadius), headY, 0.0],
          [topX + (body.head_length / 2 - headRadius), headY, 0.0]];
}

/** A palm's thickness axis: its normal signed so that its largest component is positive. */
function palmAxis(facing) {
  let largest = 0;
  for (let i = 1; i < 3; i++) if (Math.abs(facing[i]) > Math.abs(facing[largest])) largest = i;
  return facing[largest] > 0 ? facing.slice() : facing.map((v) => -v + 0);
}

/** The joints (body.pose_from_wrists) of the figure `model` describes (the site data's
 * model): wrist joints behind each palm, elbows by IK, the palms' axes, and the neck and
 * head turned by `headDegrees` where the motion turns them. */
export function pose(wrists, model, motion, headDegrees = null) {
  const body = model.body;
  const offset = body.forearm_radius_wrist - body.palm_thickness / 2 +
    body.wrist_joint_clearance;
  const joints = [0, 1].map((i) => sub(wrists[i], scale(motion.hands[i].facing, offset)));
  const elbows = [0, 1].map((i) => twoBoneIk(model.shoulders[i], joints[i],
                                             body.upper_arm_length, body.forearm_length,
                                             motion.hands[i].elbow_pole, model.ik_epsilon));
  const [base, top, back, front] = neckAndHead(model);
  const turn = (p) => (headDegrees === null ? p : rotate(p, base, motion.head.axis, headDegrees));
  return { wrists, wristJoints: joints, elbows,
           palmAxes: motion.hands.map((hand) => palmAxis(hand.facing)),
           neck: [base, turn(top)], head: [turn(back), turn(front)] };
}

/** The figure's parts (body.figure): capsules (neck, head, upper arms, forearms) as
 * [start xyz, start radius, end xyz, end radius] and slabs (torso, hands, then the
 * motion's props) as centre, axes (rows), half extents, corner radius and colour (the
 * scene's, `scene`, for the torso and hands); paper frame. */
export function figure(p, model, scene, motion) {
  const body = model.body, shoulders = model.shoulders;
  const headRadius = body.head_breadth / 2;
  const capsule = (a, ra, b, rb) => [a[0], a[1], a[2], ra, b[0], b[1], b[2], rb];
  const capsules = [
    capsule(p.neck[0], body.neck_radius, p.neck[1], body.neck_radius),
    capsule(p.head[0], headRadius, p.head[1], headRadius),
    capsule(shoulders[0], body.upper_arm_radius, p.elbows[0], body.upper_arm_radius),
    capsule(shoulders[1], body.upper_arm_radius, p.elbows[1], body.upper_arm_radius),
    capsule(p.elbows[0], body.forearm_radius_elbow, p.wristJoints[0],
            body.forearm_radius_wrist),
    capsule(p.elbows[1], body.forearm_radius_elbow, p.wristJoints[1],
            body.forearm_radius_wrist),
  ];
  const hands = [0, 1].map((i) => {  // body.hand_frames
    const forearm = sub(p.wristJoints[i], p.elbows[i]);
    const thickness = p.palmAxes[i];
    const length = unit(sub(forearm, scale(thickness, dot(forearm, thickness))));
    const breadth = cross(thickness, length);
    return { centre: add(p.wrists[i], scale(length, body.hand_length / 2)),
             axes: [length, breadth, thickness] };
  });
  const handHalf = [body.hand_length / 2, body.hand_breadth / 2, body.palm_thickness / 2];
  const still = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
  const [torsoColour, ...handColours] = scene.slab_colours;
  const slabs = [
    { centre: body.torso_center.slice(), axes: still, half: body.torso_half_extents.slice(),
      radius: body.torso_corner_radius, colour: torsoColour },
    ...hands.map((h, i) => ({ centre: h.centre, axes: h.axes, half: handHalf,
                              radius: body.hand_corner_radius, colour: handColours[i] })),
    ...motion.props.map((prop) => ({ centre: prop.center.slice(), axes: still,
                                     half: prop.half_extents.slice(),
                                     radius: prop.corner_radius, colour: prop.colour })),
  ];
  return { capsules, slabs };
}

/** Everything at time t of a schedule: wrists, joints, the figure (`model` and `scene`
 * the site data's). */
export function at(s, t, model, scene) {
  const w = wristsAt(s, t);
  const p = pose(w.wrists, model, s.motion, w.headDegrees);
  return { clap: w.clap, tInClap: w.tInClap, headDegrees: w.headDegrees, pose: p,
           figure: figure(p, model, scene, s.motion) };
}

/** Paper frame (x anterior, y up, z left) to a right-handed one: (z, y, x). */
export const toRightHanded = (p) => [p[2], p[1], p[0]];

/** The camera's vertical field of view in a width x height view (Camera.fov_y_for). */
export function fovY(camera, width, height) {
  const distance = norm(sub(camera.position, camera.target));
  const fitting = 2 * Math.atan(camera.half_width_needed / distance / (width / height)) *
    180 / Math.PI;
  return Math.max(camera.fov_y_deg, fitting);
}

/** pyrr's create_look_at, row vectors (p_camera = [p, 1] M), as a row-major array. */
export function lookAt(eye, target, up) {
  const f = unit(sub(target, eye));
  const s = unit(cross(f, up));
  const u = unit(cross(s, f));
  return [s[0], u[0], -f[0], 0, s[1], u[1], -f[1], 0, s[2], u[2], -f[2], 0,
          -dot(s, eye), -dot(u, eye), dot(f, eye), 1];
}

/** pyrr's create_perspective_projection (row vectors), row-major. */
export function perspective(fovYDeg, aspect, near, far) {
  const ymax = near * Math.tan(fovYDeg * Math.PI / 360);
  const xmax = ymax * aspect;
  const e = 2 * near / (2 * xmax), f = 2 * near / (2 * ymax);
  const c = -(far + near) / (far - near), d = -2 * far * near / (far - near);
  return [e, 0, 0, 0, 0, f, 0, 0, 0, 0, c, -1, 0, 0, d, 0];
}

export function multiply(a, b) {  // row-major 4x4
  const out = new Array(16).fill(0);
  for (let r = 0; r < 4; r++)
    for (let c = 0; c < 4; c++)
      for (let k = 0; k < 4; k++) out[4 * r + c] += a[4 * r + k] * b[4 * k + c];
  return out;
}

/** The camera's matrices in a view: world to camera, and world to clip (row vectors,
 * right-handed frame), as scene.Camera.world_to_camera and world_to_clip. */
export function cameraMatrices(camera, width, height) {
  const toCamera = lookAt(toRightHanded(camera.position), toRightHanded(camera.target),
                          toRightHanded(camera.up));
  const fov = fovY(camera, width, height);
  const toClip = multiply(toCamera, perspective(fov, width / height, camera.near, camera.far));
  const focalPx = height / (2 * Math.tan(fov * Math.PI / 180 / 2));
  return { toCamera, toClip, fov, focalPx };
}

/** Paper-frame points to pixels (x right, y down) in a width x height view (scene.project). */
export function project(matrices, point, width, height) {
  const p = toRightHanded(point);
  const m = matrices.toClip;
  const clip = [0, 1, 2, 3].map((c) => p[0] * m[c] + p[1] * m[4 + c] + p[2] * m[8 + c] + m[12 + c]);
  return [(clip[0] / clip[3] + 1) / 2 * width, (1 - clip[1] / clip[3]) / 2 * height];
}
