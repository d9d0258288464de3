/* The page's entry (index.html loads it, and jatos.html on a JATOS server): ?preview=1
 * draws one frame for checks, ?live=1 plays the stimuli, else the experiment runs, its
 * steps kept by `clapview web serve` or, under JATOS (jatos.js loaded first), by the page
 * itself (study.js). The site's data is clapview-data.js, written by the build. */
import { data } from "./clapview-data.js";
import { run } from "./experiment.js";
import { live, preview } from "./page.js";
import { JatosStudy } from "./study.js";

function failed(error) {
  document.title = `error: ${error.message}`;
  document.body.textContent = `clapview: ${error.message}`;
}

// the page around the stimuli in the renderer's background (clapview/scene.py's)
document.documentElement.style.background =
  `rgb(${data.scene.background.map((c) => Math.round(c * 255)).join(", ")})`;
const query = new URLSearchParams(location.search);
try {
  if (query.get("preview") === "1") {
    preview(data, query);
    document.title = "ready";
  } else if (query.get("live") === "1") {
    live(data, query);
  } else if (window.jatos) {  // jatos.html, on a JATOS server: the page keeps the steps
    window.jatos.onLoad(() => run(data, query, new JatosStudy(data, window.jatos))
      .catch(failed));
  } else {
    run(data, query).catch(failed);
  }
} catch (error) {
  failed(error);
}
