/* clapview's WebGL2 renderer: the GL renderer's analytic-coverage drawing (clapview/render/
 * gl.py, its in-place path) for a page. The programs are the GL renderer's own shaders in
 * GLSL ES 3.00; the passes, template meshes, the Frame block's layout and every other
 * number are what the build wrote from clapview/render/ (the site data's `render`), the
 * camera, light and colours from clapview/scene/scene.py (its `scene`); the figure comes from
 * model.js. An ES module. */
import * as M from "./model.js";

function decode(text, Type) {
  const bytes = Uint8Array.from(atob(text), (c) => c.charCodeAt(0));
  return new Type(bytes.buffer);
}

function compile(gl, vertexSource, fragmentSource, what) {
  const program = gl.createProgram();
  for (const [type, source] of [[gl.VERTEX_SHADER, vertexSource],
                                [gl.FRAGMENT_SHADER, fragmentSource]]) {
    const shader = gl.createShader(type);
    gl.shaderSource(shader, source);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS))
      throw new Error(`${what}: ${gl.getShaderInfoLog(shader)}`);
    gl.attachShader(program, shader);
  }
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS))
    throw new Error(`${what}: ${gl.getProgramInfoLog(program)}`);
  return program;
}

/** 4x4 inverse of a row-major matrix (Gauss-Jordan with partial pivoting). */
export function inverse(m) {
  const a = [0, 1, 2, 3].map((r) => [...m.slice(4 * r, 4 * r + 4), ...[0, 1, 2, 3].map((c) => Number(r === c))]);
  for (let c = 0; c < 4; c++) {
    let pivot = c;
    for (let r = c + 1; r < 4; r++) if (Math.abs(a[r][c]) > Math.abs(a[pivot][c])) pivot = r;
    [a[c], a[pivot]] = [a[pivot], a[c]];
    const p = a[c][c];
    for (let k = 0; k < 8; k++) a[c][k] /= p;
    for (let r = 0; r < 4; r++) {
      if (r === c) continue;
      const f = a[r][c];
      for (let k = 0; k < 8; k++) a[r][k] -= f * a[c][k];
    }
  }
  return a.flatMap((row) => row.slice(4));
}

// templates.py's level of detail, per primitive's size on screen
function segmentsFor(spec, radiusPx, quarterTurns, tolerancePx) {
  const ratio = Math.min(tolerancePx / Math.max(radiusPx, spec.radius_floor_px), 1.0);
  return Math.ceil(quarterTurns * (Math.PI / 2) / (2 * Math.acos(1 - ratio)));
}
function choose(choices, need) {  // choices[min(searchsorted(choices, need), last)]
  let i = 0;
  while (i < choices.length && choices[i] < need) i++;
  return choices[Math.min(i, choices.length - 1)];
}
const capsuleSegments = (spec, px, tol) =>
  choose(spec.capsule_segments, segmentsFor(spec, px, 4, tol));
function slabSteps(spec, px, tol) {
  const radius = Math.max(px, spec.radius_floor_px);
  const half = Math.acos(1 - Math.min(tol / radius, 1.0));
  return choose(spec.slab_steps,
                Math.ceil(1 / Math.tan(Math.min(2 * half, Math.PI / 4)) - spec.steps_slack));
}

export class Renderer {
  /** `spec` the site data's `render`, `scene` its `scene` (camera, light, colours). */
  constructor(gl, spec, scene) {
    this.gl = gl;
    this.spec = spec;
    this.scene = scene;
    this.frameBlock = gl.createBuffer();
    gl.bindBuffer(gl.UNIFORM_BUFFER, this.frameBlock);
    gl.bufferData(gl.UNIFORM_BUFFER, spec.frame_block.floats * 4, gl.DYNAMIC_DRAW);
    this.passes = spec.passes.map((settings, index) => {
      const programs = {};
      for (const kind of ["capsule", "slab"]) {
        const p = settings[kind];
        const program = compile(gl, p.vertex_source, p.fragment_source,
                                `pass ${index} ${kind} (${p.vertex})`);
        gl.uniformBlockBinding(program, gl.getUniformBlockIndex(program, "Frame"),
                               spec.frame_block.binding);
        gl.useProgram(program);
        const dilation = gl.getUniformLocation(program, "dilation_px");
        if (dilation) gl.uniform1f(dilation, settings.dilation_px);
        programs[kind] = { program, origin: gl.getUniformLocation(program, "viewport_origin"),
                           meshes: this.meshes(program, p.vertex, kind) };
      }
      return { settings, programs };
    });
  }

  /** A VAO per template size of this vertex shader, with its own instance buffer. */
  meshes(program, vertexShader, kind) {
    const gl = this.gl;
    const table = this.spec.meshes[vertexShader];
    const instance = kind === "capsule" ? this.spec.capsule_instance : this.spec.slab_instance;
    const out = {};
    for (const [size, mesh] of Object.entries(table.sizes)) {
      const vao = gl.createVertexArray();
      gl.bindVertexArray(vao);
      const attach = (layout, data, divisor) => {
        const buffer = gl.createBuffer();
        gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
        gl.bufferData(gl.ARRAY_BUFFER, data, divisor ? gl.DYNAMIC_DRAW : gl.STATIC_DRAW);
        const stride = layout.reduce((sum, [, n]) => sum + n, 0) * 4;
        let offset = 0;
        for (const [name, n] of layout) {
          const location = gl.getAttribLocation(program, name);
          if (location >= 0) {
            gl.enableVertexAttribArray(location);
            gl.vertexAttribPointer(location, n, gl.FLOAT, false, stride, offset);
            gl.vertexAttribDivisor(location, divisor);
          }
          offset += n * 4;
        }
        return buffer;
      };
      attach(table.layout, decode(mesh.vertices, Float32Array), 0);
      const floats = instance.reduce((sum, [, n]) => sum + n, 0);
      const instances = attach(instance, new Float32Array(this.spec.max_instances * floats), 1);
      const indices = gl.createBuffer();
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, indices);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, decode(mesh.indices, Int32Array), gl.STATIC_DRAW);
      out[size] = { vao, instances, count: mesh.count };
    }
    gl.bindVertexArray(null);
    return out;
  }

  /** The Frame block (shaders/frame.glsl) of a view of this size, as gl.py writes it,
   * each member where the layout the build shipped (render/frame_block.py) puts it. */
  frameBlock_(camera, light, width, height) {
    const m = M.cameraMatrices(camera, width, height);
    const layout = this.spec.frame_block;
    const members = {
      view_projection: m.toClip, inverse_view_projection: inverse(m.toClip),
      light_direction: M.toRightHanded(M.unit(light.direction)), diffuse: light.diffuse,
      eye: M.toRightHanded(camera.position), ambient: light.ambient,
      camera_right: [m.toCamera[0], m.toCamera[4], m.toCamera[8]], focal_px: m.focalPx,
      camera_up: [m.toCamera[1], m.toCamera[5], m.toCamera[9]],
      depth_push_px: this.spec.edge_depth_push_px, viewport_size: [width, height],
      band_inner_px: this.spec.band_inner_px, band_outer_px: this.spec.band_outer_px };
    const block = new Float32Array(layout.floats);
    for (const [name, [first, length]] of Object.entries(layout.members)) {
      const value = members[name];
      if (value === undefined || [value].flat().length !== length) {
        throw new Error(`the Frame block's ${name} is not one render.js writes`);
      }
      block.set([value].flat(), first);
    }
    return { block, matrices: m };
  }

  /** Each pass's draws for one figure (plan.template_draws): farthest primitive first,
   * each with the template its size on screen needs, grouped by template. */
  draws(figure, matrices) {
    const toCamera = matrices.toCamera;
    const forward = [-toCamera[2], -toCamera[6], -toCamera[10]];
    const depthOf = (p) => M.dot(M.toRightHanded(p), forward);
    const cameraDepth = (p) => {  // -(camera-space z), as pixels_per_unit
      const r = M.toRightHanded(p);
      return -(r[0] * toCamera[2] + r[1] * toCamera[6] + r[2] * toCamera[10] + toCamera[14]);
    };
    const scaleAt = (p) => matrices.focalPx / Math.max(cameraDepth(p), this.scene.camera.near);
    const items = [];
    figure.capsules.forEach((c, i) => {
      const a = c.slice(0, 3), b = c.slice(4, 7);
      const row = [...M.toRightHanded(a), c[3], ...M.toRightHanded(b), c[7],
                   ...this.scene.capsule_colours[i]];
      items.push({ kind: "capsule", depth: depthOf([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2,
                                                    (a[2] + b[2]) / 2]),
                   px: Math.max(c[3], c[7]) * Math.max(scaleAt(a), scaleAt(b)), row });
    });
    figure.slabs.forEach((s) => {
      const axes = s.axes.map(M.toRightHanded);
      const det = M.dot(axes[0], M.cross(axes[1], axes[2]));
      if (det < 0) axes[2] = axes[2].map((v) => -v);  // plan._right_handed_axes
      const row = [...M.toRightHanded(s.centre), ...axes.flat(), ...s.half, s.radius,
                   ...s.colour];
      items.push({ kind: "slab", depth: depthOf(s.centre), px: s.radius * scaleAt(s.centre),
                   row });
    });
    items.sort((p, q) => q.depth - p.depth);
    return this.passes.map(({ settings }) => {
      const groups = [];
      for (const kind of ["capsule", "slab"]) {
        const chosen = items.filter((item) => item.kind === kind).map((item) => ({
          item, lod: kind === "capsule"
            ? capsuleSegments(this.spec, item.px, settings.capsule_tolerance_px)
            : slabSteps(this.spec, item.px, settings.slab_tolerance_px) }));
        for (const lod of [...new Set(chosen.map((c) => c.lod))].sort((a, b) => a - b)) {
          const rows = chosen.filter((c) => c.lod === lod).map((c) => c.item.row);
          groups.push({ kind, lod: String(lod), data: new Float32Array(rows.flat()),
                        count: rows.length });
        }
      }
      return groups;
    });
  }

  /** Draw figures (model.figure's, one or four for 2x2 in reading order) into the
   * drawing buffer, width x height pixels. */
  render(figures, width, height, camera = this.scene.camera, light = this.scene.light) {
    const gl = this.gl;
    gl.viewport(0, 0, width, height);
    gl.disable(gl.SCISSOR_TEST);
    gl.depthMask(true);
    gl.clearColor(...this.scene.background, 1.0);
    gl.clearDepth(1.0);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.depthFunc(gl.LESS);
    const rects = views(figures.length, width, height);
    figures.forEach((figure, v) => {
      const [x, y, w, h] = rects[v];
      gl.viewport(x, y, w, h);
      const { block, matrices } = this.frameBlock_(camera, light, w, h);
      gl.bindBuffer(gl.UNIFORM_BUFFER, this.frameBlock);
      gl.bufferSubData(gl.UNIFORM_BUFFER, 0, block);
      gl.bindBufferBase(gl.UNIFORM_BUFFER, this.spec.frame_block.binding, this.frameBlock);
      const draws = this.draws(figure, matrices);
      this.passes.forEach(({ settings, programs }, index) => {
        gl.enable(gl.DEPTH_TEST);
        gl.enable(gl.CULL_FACE);
        if (settings.blended) {
          gl.enable(gl.BLEND);
          gl.blendFuncSeparate(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA, gl.ONE,
                               gl.ONE_MINUS_SRC_ALPHA);
          gl.depthMask(false);
          gl.enable(gl.POLYGON_OFFSET_FILL);
          gl.polygonOffset(settings.slope_offset, 0.0);
        } else {
          gl.disable(gl.BLEND);
          gl.disable(gl.POLYGON_OFFSET_FILL);
          gl.depthMask(true);
        }
        for (const group of draws[index]) {
          const p = programs[group.kind];
          gl.useProgram(p.program);
          if (p.origin) gl.uniform2f(p.origin, x, y);
          const mesh = p.meshes[group.lod];
          gl.bindVertexArray(mesh.vao);
          gl.bindBuffer(gl.ARRAY_BUFFER, mesh.instances);
          gl.bufferSubData(gl.ARRAY_BUFFER, 0, group.data);
          gl.drawElementsInstanced(gl.TRIANGLES, mesh.count, gl.UNSIGNED_INT, 0, group.count);
        }
        gl.disable(gl.POLYGON_OFFSET_FILL);
        gl.depthMask(true);
      });
    });
    gl.bindVertexArray(null);
    gl.disable(gl.BLEND);
  }
}

/** Views of a frame (x, y, w, h; GL's lower-left origin), as scene.view_layout. */
export function views(count, width, height) {
  if (count === 1) return [[0, 0, width, height]];
  const left = Math.floor(width / 2), top = Math.floor(height / 2);
  const right = width - left, bottom = height - top;
  const layout = [[0, 0, left, top], [left, 0, right, top], [0, top, left, bottom],
                  [left, top, right, bottom]];  // top-left origin, reading order
  return layout.map(([x, y, w, h]) => [x, height - y - h, w, h]);
}

