/* The page: ?preview=1 draws one frame for checks; otherwise the stimuli play live, each
 * frame drawn at its own requestAnimationFrame timestamp (the motion is continuous in
 * time, so any refresh rate shows it without judder), with the frame timing logged as
 * the local player logs it. */
(function (root) {
  "use strict";
  const M = root.clapviewModel, R = root.clapviewRender;
  const DROP_THRESHOLD = 1.2;  // PsychoPy's refreshThreshold: an interval over 1.2 x the refresh

  function figuresAt(data, ids, magnitude, time) {
    return ids.map((id) => {
      const s = data.schedules[id] && data.schedules[id][magnitude];
      if (!s) throw new Error(`no condition ${id} at magnitude ${magnitude}`);
      return M.at(schedule(s, data.motion), time).figure;
    });
  }
  const schedules = new Map();
  function schedule(s, motion) {  // the motion the site shows (model.js's clap if none)
    if (!schedules.has(s)) schedules.set(s, M.schedule(s.periods, s.amplitudes,
                                                       motion || M.CLAP));
    return schedules.get(s);
  }

  /** A WebGL2 canvas of width x height device pixels (kept: its frame stays readable,
   * for screenshots of a preview). */
  function canvasOf(width, height, keep = true) {
    const canvas = document.createElement("canvas");
    sized(canvas, width, height);
    const gl = canvas.getContext("webgl2", { antialias: false, depth: true, alpha: false,
                                             preserveDrawingBuffer: keep });
    if (!gl) throw new Error("this browser has no WebGL2");
    return { canvas, gl };
  }
  function sized(canvas, width, height) {
    canvas.width = width;
    canvas.height = height;
    canvas.style.width = `${width / devicePixelRatio}px`;
    canvas.style.height = `${height / devicePixelRatio}px`;
  }

  function ids(query) {
    return query.get("quad") ? query.get("quad").split(",") : [query.get("condition") || "ii"];
  }

  /** One frame, then document.title = "ready" (or "error: ..."). */
  function preview(data, query) {
    document.body.className = "preview";
    const [width, height] = (query.get("size") || "640x512").split("x").map(Number);
    const { canvas, gl } = canvasOf(width, height);
    canvas.className = "preview";
    document.body.appendChild(canvas);
    const renderer = new R.Renderer(gl, data.render);
    const time = Number(query.get("time") || "0");
    const magnitude = query.get("magnitude") || "medium";
    const figures = figuresAt(data, ids(query), magnitude, time);
    renderer.render(figures, width, height);
    gl.finish();
    if (gl.getError() !== gl.NO_ERROR) throw new Error("WebGL reported an error");
    // where the wrists are on the canvas, for the checks (model.js's camera)
    const rects = R.views(figures.length, width, height);
    root.clapviewPreview = {
      wrists_px: figures.map((f, v) => {
        const [x, y, w, h] = rects[v];
        const m = M.cameraMatrices(M.CAMERA, w, h);
        const state = M.at(schedule(data.schedules[ids(query)[v]][magnitude], data.motion),
                           time);
        return state.pose.wrists.map((p) => {
          const [px, py] = M.project(m, p, w, h);
          return [x + px, height - y - h + py];
        });
      }),
    };
  }

  /** Frame timing as the local player's summary: intervals, refresh estimate, drops. */
  class FrameTimes {
    constructor() { this.stamps = []; this.hidden = false; }
    add(stamp) { this.stamps.push(stamp); }
    intervals() { return this.stamps.slice(1).map((t, i) => t - this.stamps[i]); }
    summary() {
      const gaps = this.intervals();
      const sorted = [...gaps].sort((a, b) => a - b);
      const refresh = sorted.length ? sorted[Math.floor(sorted.length / 2)] : NaN;
      const mean = gaps.reduce((s, g) => s + g, 0) / Math.max(gaps.length, 1);
      const sd = Math.sqrt(gaps.reduce((s, g) => s + (g - mean) ** 2, 0) /
                           Math.max(gaps.length, 1));
      return { frames: this.stamps.length, refresh_ms: refresh,
               refresh_hz: 1000 / refresh, interval_ms_mean: mean, interval_ms_sd: sd,
               interval_ms_max: sorted.length ? sorted[sorted.length - 1] : NaN,
               dropped_frames: gaps.filter((g) => g > DROP_THRESHOLD * refresh).length,
               hidden: this.hidden, width: 0, height: 0,
               device_pixel_ratio: devicePixelRatio };
    }
  }

  /** ?live=1: the stimuli live: a condition (or ?quad) at a magnitude, for ?duration seconds or
   * until the page closes; keys 1-9, 0 switch conditions, Q toggles 2x2, as `play`. */
  function live(data, query) {
    document.body.className = "live";
    const width = Math.round(innerWidth * devicePixelRatio);
    const height = Math.round(innerHeight * devicePixelRatio);
    const { canvas, gl } = canvasOf(width, height);
    document.body.appendChild(canvas);
    const renderer = new R.Renderer(gl, data.render);
    const magnitude = query.get("magnitude") || "medium";
    const shown = { ids: ids(query) };
    const duration = query.has("duration") ? Number(query.get("duration")) * 1000 : Infinity;
    const times = new FrameTimes();
    const status = document.getElementById("status");
    document.addEventListener("visibilitychange", () => {
      if (document.hidden) times.hidden = true;  // rAF stops in a hidden tab
    });
    const digits = ["i", "ii", "iii", "iv", "v", "vi", "vii", "viii", "ix", "x"];
    document.addEventListener("keydown", (event) => {
      const index = "1234567890".indexOf(event.key);
      if (index >= 0) shown.ids = [digits[index]];
      if (event.key === "q") shown.ids = shown.ids.length === 4 ? ["ii"] : ["i", "ii", "iii", "x"];
    });
    let start = null;
    function frame(stamp) {
      if (start === null) start = stamp;
      const elapsed = stamp - start;
      if (elapsed > duration) {
        times.add(stamp);  // the refresh it ended at: the last frame's time on screen, logged
        root.clapviewLive = times.summary();
        root.clapviewLive.width = width;
        root.clapviewLive.height = height;
        root.clapviewLive.intervals_ms = times.intervals();
        document.title = "done";
        return;
      }
      times.add(stamp);
      renderer.render(figuresAt(data, shown.ids, magnitude, elapsed / 1000), width, height);
      if (status && times.stamps.length % 30 === 0) {
        const s = times.summary();
        status.textContent = `${shown.ids.join(",")} ${magnitude}: ${s.refresh_hz.toFixed(1)} Hz, ` +
          `${s.dropped_frames} dropped of ${s.frames}`;
      }
      requestAnimationFrame(frame);
    }
    requestAnimationFrame(frame);
  }

  function main() {
    const query = new URLSearchParams(location.search);
    try {
      const data = root.CLAPVIEW_DATA;
      if (query.get("preview") === "1") {
        preview(data, query);
        document.title = "ready";
      } else if (query.get("live") === "1") {
        live(data, query);
      } else {
        const failed = (error) => {
          document.title = `error: ${error.message}`;
          document.body.textContent = `clapview: ${error.message}`;
        };
        if (root.jatos) {  // jatos.html, on a JATOS server: the page keeps the steps
          root.jatos.onLoad(() => root.clapviewExperiment.run(
            data, query, new root.clapviewStudy.JatosStudy(data, root.jatos)).catch(failed));
        } else {
          root.clapviewExperiment.run(data, query).catch(failed);
        }
      }
    } catch (error) {
      document.title = `error: ${error.message}`;
      document.body.textContent = `clapview: ${error.message}`;
    }
  }
  root.clapviewPage = { main, FrameTimes, DROP_THRESHOLD, figuresAt, canvasOf, sized };
})(window);
