"""`clapview web build`: a protocol as a static site that runs in a browser with nothing
fetched from elsewhere. The page draws the stimuli live with WebGL2 from the same data the
local renderer uses: each condition's T(n) and A(n) from the shipped, checksummed series,
the GL renderer's shaders translated to GLSL ES 3.00 from the same files (shaders/), its
analytic anti-aliasing passes and template meshes as the renderer builds them."""

import base64
import json
from importlib import resources

import numpy as np

from clapview import stimuli
from clapview.model.conditions import CONDITION_IDS, MAGNITUDES
from clapview.render import antialiasing, templates
from clapview.render.mesh import load_shader

GLSL_ES = "#version 300 es\nprecision highp float;\nprecision highp int;"
# each vertex shader's template (templates.py), its vertex layout, and the sizes it comes in
TEMPLATES = {
    "capsule.vert": (templates.capsule_template, (("template_uv", 2), ("template_cap", 1)),
                     templates.CAPSULE_SEGMENTS),
    "capsule_band.vert": (templates.capsule_band_template, (("template_band", 4),),
                          templates.CAPSULE_SEGMENTS),
    "slab.vert": (templates.slab_template, (("template_normal", 3), ("template_sign", 3)),
                  templates.SLAB_STEPS),
    "slab_band.vert": (templates.slab_band_template, (("template_band", 4),),
                       templates.SLAB_STEPS),
}
FULLSCREEN_TEXT = {"ja": "この実験は全画面で表示します。「次へ」で全画面に戻ってください。",
                   "en": "This study is shown full screen: press Next to go back to it."}
CAPSULE_INSTANCE = (("start_radius", 4), ("end_radius", 4), ("colour", 3))
SLAB_INSTANCE = (("centre", 3), ("axis0", 3), ("axis1", 3), ("axis2", 3), ("half_extent", 3),
                 ("corner_radius", 1), ("colour", 3))
STATIC_FILES = ("index.html", "model.js", "render.js", "page.js", "experiment.js",
                "study.js", "experiment.css")
# the vendored libraries the pages load (clapview/web/vendor/, from tools/vendor_web.py)
VENDORED = ("jspsych/index.browser.min.js", "jspsych/jspsych.css", "jspsych/LICENSE",
            "versions.json")


def glsl_es(name):
    """A shader of shaders/ (includes resolved, defines placed, as the GL renderer loads
    it) in GLSL ES 3.00, for WebGL2: only the version line differs."""
    source = load_shader(name)
    first, rest = source.split("\n", 1)
    if first.strip() != "#version 330 core":
        raise ValueError(f"{name}: expected '#version 330 core' first, found {first!r}")
    return f"{GLSL_ES}\n{rest}"


def _packed(array, dtype):
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode()


def render_spec(antialias="analytic"):
    """What the WebGL2 renderer needs of the GL renderer's mode: each pass's programs
    (GLSL ES sources), tessellation tolerances, dilation and blending; each template mesh
    (base64 float32 vertices, int32 indices); the level-of-detail tables and constants."""
    mode = antialiasing.choose(antialias, 0, 0)
    passes = []
    used = set()
    for settings in mode.passes:
        passes.append({
            "capsule": {"vertex": settings.capsule_vertex,
                        "vertex_source": glsl_es(settings.capsule_vertex),
                        "fragment_source": glsl_es(settings.capsule_fragment)},
            "slab": {"vertex": settings.slab_vertex,
                     "vertex_source": glsl_es(settings.slab_vertex),
                     "fragment_source": glsl_es(settings.slab_fragment)},
            "capsule_tolerance_px": settings.capsule_tolerance_px,
            "slab_tolerance_px": settings.slab_tolerance_px,
            "dilation_px": settings.dilation_px, "blended": settings.blended,
            "slope_offset": settings.slope_offset})
        used |= {settings.capsule_vertex, settings.slab_vertex}
    meshes = {}
    for shader in sorted(used):
        make, layout, sizes = TEMPLATES[shader]
        meshes[shader] = {"layout": layout, "sizes": {}}
        for size in sizes:
            vertices, indices = make(size)
            meshes[shader]["sizes"][str(size)] = {"vertices": _packed(vertices, "<f4"),
                                                  "indices": _packed(indices, "<i4"),
                                                  "count": int(len(indices))}
    return {"antialias": mode.name, "passes": passes, "meshes": meshes,
            "capsule_instance": CAPSULE_INSTANCE, "slab_instance": SLAB_INSTANCE,
            "capsule_segments": templates.CAPSULE_SEGMENTS,
            "slab_steps": templates.SLAB_STEPS,
            "edge_depth_push_px": antialiasing.EDGE_DEPTH_PUSH_PX,
            "band_inner_px": antialiasing.BAND_INNER_PX,
            "band_outer_px": antialiasing.BAND_OUTER_PX}


def schedules(schedule=None, conditions=()):
    """Every condition's T(n) and A(n) at every magnitude, from the series in use, and
    those of `conditions` (a protocol's, such as "ii:phase", with their own control);
    `schedule(condition, magnitude)` (a protocol's, with its control) or the shipped
    series' own."""
    schedule = schedule or stimuli.schedule_for
    return {condition: {magnitude: {"periods": s.periods.tolist(),
                                    "amplitudes": s.amplitudes.tolist()}
                        for magnitude in MAGNITUDES
                        for s in [schedule(condition, magnitude)]}
            for condition in dict.fromkeys(CONDITION_IDS + tuple(conditions))}


def page_text(lang, record_fields=()):
    """What the experiment's pages say: the sheet's pairs and the screens' texts in `lang`
    (clapview.experiment.sheet, as the local sheet), and the participant record's
    questions."""
    from clapview.experiment import record, sheet

    return {"items": [list(sheet.labels(item, lang)) for item in sheet.ITEM_NUMBERS],
            "scores": list(sheet.SCORES),
            "text": {**sheet.TEXT[lang], "fullscreen": FULLSCREEN_TEXT[lang]},
            "declined": {"value": record.DECLINED, "text": record.DECLINED_TEXT[lang]},
            "record": [{"name": f.name, "question": f.question[lang], "kind": f.kind,
                        "choices": list(f.choices),
                        "choice_text": list(f.choice_text[lang]) if f.choice_text else [],
                        "low": f.low, "high": f.high} for f in record_fields]}


def motion_data(motion=None):
    """A motion (rhythm.RhythmicMotion; None: the clap) as model.js takes it: its hands'
    origins, paths, facings and poles, the head's path, the props."""
    from dataclasses import asdict

    from clapview.model.rhythm import CLAP

    described = asdict(motion or CLAP)
    return {key: described[key] for key in ("name", "mean_period_s", "mean_amplitude",
                                             "hands", "head", "props")}


def site_data(protocol=None, lang="ja", record_fields=(), schedule=None, motion=None):
    """The page's data, as the script clapview-data.js sets it: `motion` the protocol's
    (None: the clap), the schedules of its T_avg and A_avg."""
    conditions = (protocol or {}).get("conditions", ())
    return {"render": render_spec(), "schedules": schedules(schedule, conditions),
            "motion": motion_data(motion),
            "manifest": stimuli.read_manifest(stimuli.series_dir()),
            "protocol": protocol, "lang": lang, "page": page_text(lang, record_fields)}


def static_text(name):
    return (resources.files("clapview.web") / "static" / name).read_text(encoding="utf-8")


def data_script(data):
    return "window.CLAPVIEW_DATA = " + json.dumps(data, separators=(",", ":")) + ";\n"


def archive_name(protocol_name):
    """A protocol's name as a file's (letters, digits, - and _)."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in protocol_name)


def jatos_page(index):
    """index.html as a JATOS component: JATOS's own jatos.js (served by JATOS) loaded
    first, which sends the page down study.js's way."""
    marker = '<link rel="icon" href="data:,">\n'
    if marker not in index:
        raise ValueError("index.html lost its icon line, where jatos.js goes")
    return index.replace(marker, marker + '<script src="jatos.js"></script>\n', 1)


def build_site(protocol_name, out_dir, lang="ja", jatos=False):
    """Write the site of a protocol into `out_dir` (new, or an empty folder), whole: it is
    assembled beside it and moved into place, so a failure leaves nothing. With `jatos`,
    also jatos.html (the JATOS component) and PROTOCOL.jzip, the JATOS study archive of
    the site. Returns the files written."""
    from clapview import __version__
    from clapview.errors import ClapviewError
    from clapview.experiment import protocol as protocols
    from clapview.files import check_output_folder, remove_folder, staging_folder, \
        write_failure

    proto = protocols.load(protocol_name)
    out = check_output_folder(out_dir, "--out")
    if out.exists() and any(out.iterdir()):
        raise ClapviewError(f"--out {out_dir} is not empty: a site is built into a new or "
                            "empty folder, never over other files")
    described = {"name": proto.name, "experiment": proto.experiment,
                 "presentation_s": proto.presentation_s, "blind": proto.blind,
                 "order": proto.order, "magnitudes": list(proto.magnitudes),
                 "conditions": list(proto.conditions), "revision": proto.revision,
                 "break_s": proto.break_s, "min_refresh_hz": proto.min_refresh_hz,
                 "fullscreen": proto.fullscreen, "practice": proto.practice,
                 "control": proto.control, "control_seed": proto.control_seed,
                 "break_every": proto.break_every, "counterbalance": proto.counterbalance,
                 "block_orders": protocols.block_orders(proto.counterbalance,
                                                        len(proto.magnitudes)),
                 "source": proto.source}
    data = site_data(described, lang, proto.record, proto.schedule, proto.motion)
    files = {"clapview-data.js": data_script(data),
             **{name: static_text(name) for name in STATIC_FILES},
             "site.json": json.dumps({"clapview": __version__, "protocol": proto.name,
                                      "protocol_source": proto.source,
                                      "lang": lang, "antialias": data["render"]["antialias"],
                                      "series": data["manifest"]}, indent=1) + "\n"}
    vendor = resources.files("clapview.web") / "vendor"
    files.update({f"vendor/{name}": (vendor / name).read_bytes() for name in VENDORED})
    if jatos:
        from clapview.web.jatos import study_archive

        files["jatos.html"] = jatos_page(files["index.html"])
        files[f"{archive_name(proto.name)}.jzip"] = study_archive(
            dict(files), proto.name, f"clapview {__version__}: protocol {proto.name} "
            f"(experiment {proto.experiment}), {lang}")
    staging = staging_folder(out)
    try:
        for name, content in files.items():
            (staging / name).parent.mkdir(exist_ok=True, parents=True)
            if isinstance(content, bytes):
                (staging / name).write_bytes(content)
            else:
                (staging / name).write_text(content, encoding="utf-8")
        if out.exists():
            out.rmdir()  # empty, as checked
        staging.rename(out)
    except OSError as error:
        remove_folder(staging)
        raise write_failure(error, out, "site") from None
    except BaseException:
        remove_folder(staging)
        raise
    return sorted(files)
