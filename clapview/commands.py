"""What each `clapview` command does, once its arguments are parsed: check the outputs,
call one library function, print (SPEC section 11). The parser is clapview.cli's."""

import io
import json
import sys
from pathlib import Path

import numpy as np

from clapview import arguments as types
from clapview import defaults
from clapview.errors import ClapviewError
from clapview.files import check_input, check_output_file, check_output_folder


def _samples(args):
    """--samples, which only MSAA uses: refused with another mode rather than ignored."""
    if args.samples is None:
        return defaults.SAMPLES
    if args.antialias != "msaa":
        raise ClapviewError(f"--samples applies to --antialias msaa only, not to "
                            f"--antialias {args.antialias}")
    return args.samples


def _schedule(args):
    from clapview import stimuli

    return stimuli.schedule_for(args.condition, args.magnitude, args.cf, args.beta)


def _check_out(path, inputs=()):
    """--out checked before any work ("-" or none: standard output)."""
    if path not in (None, "-"):
        check_output_file(path, "--out", inputs)


def _write_output(path, data):
    """Bytes to a file atomically (an unwritable path changes nothing), or to stdout."""
    from clapview.files import write_atomic

    if path in (None, "-"):
        sys.stdout.buffer.write(data)
        sys.stdout.flush()
    else:
        write_atomic(path, data)


def cmd_conditions(args):
    from clapview.model import conditions

    rows = conditions.table_rows()
    if args.json:
        print(json.dumps({"conditions": rows, "magnitudes": conditions.MAGNITUDES}, indent=2))
        return
    print(f"{'id':<6}{'target':<22}{'beta':<6}{'T_f':<5}{'A_f':<5}")
    for row in rows:
        beta = "-" if row["beta"] is None else f"{row['beta']:g}"
        target = f"({row['target']}) {row['target_name']}"
        print(f"{row['id']:<6}{target:<22}{beta:<6}{row['T_f']!s:<5}{row['A_f']!s:<5}")
    print("magnitudes: " + ", ".join(f"{k} c_f = {v:g}" for k, v in conditions.MAGNITUDES.items()))


def cmd_trajectory(args):
    from clapview.model import motion, schedule

    _check_out(args.out)
    clap_schedule = _schedule(args)
    total = schedule.frame_count(clap_schedule.duration_s, args.fps)
    first, last = args.frames if args.frames else (0, None)
    if last is None and first >= total:
        raise ClapviewError(f"--frames {first}: starts past the stimulus's last frame "
                            f"({total} frames at {args.fps:g} fps)")
    last = total if last is None else last
    if last - first > types.MAX_TRAJECTORY_FRAMES:
        raise ClapviewError(f"--frames {first}:{last} is over the limit of "
                            f"{types.MAX_TRAJECTORY_FRAMES} frames a trajectory")
    frames = np.arange(first, last)
    table = motion.trajectory_table(
        frames, motion.motion_at(clap_schedule, motion.frame_times(frames, args.fps))
    )
    integer = {"frame", "clap"}
    rows = [
        [int(value) if name in integer else value
         for name, value in zip(motion.TRAJECTORY_COLUMNS, row)]
        for row in table.tolist()
    ]
    if args.format == "csv":
        lines = [",".join(motion.TRAJECTORY_COLUMNS)] + [",".join(map(repr, row)) for row in rows]
        data = ("\n".join(lines) + "\n").encode()
    else:
        objects = [dict(zip(motion.TRAJECTORY_COLUMNS, row)) for row in rows]
        data = (json.dumps(objects) + "\n").encode()
    _write_output(args.out, data)


def cmd_stimuli_generate(args):
    from clapview import stimuli

    check_output_folder(args.dir, "--dir")
    for path in stimuli.generate(args.dir, force=args.force):
        print(path)


def cmd_stimuli_check(args):
    from clapview import stimuli

    if args.dir is not None:
        check_input(args.dir, "stimulus folder (--dir)", folder=True)
    results = stimuli.check(args.dir)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for r in results:
            fits = (f"literal {r['beta_fit_literal']:.4f}, exact {r['beta_fit_exact']:.4f}"
                    if "beta_fit_exact" in r else "unreadable")
            verdict = "ok" if r["ok"] else "FAILED: " + "; ".join(r["problems"])
            print(f"beta {r['beta']:g}: seed {r['seed']}, n {r['n']}, {fits}: {verdict}")
    if not all(r["ok"] for r in results):
        raise ClapviewError("stimulus check failed: " + "; ".join(
            p for r in results for p in r["problems"]))


def cmd_plot(args):
    from clapview import plots

    _check_out(args.out)
    _write_output(args.out, plots.plot(args.kind))


def _animations(args):
    from clapview.apps import offscreen

    ids = offscreen.parse_quad(args.quad) if args.quad else [args.condition]
    return offscreen.stimulus_animations(ids, args.magnitude, args.cf, args.beta)


def cmd_snapshot(args):
    from clapview.apps import offscreen

    if not args.quad and not args.condition:
        raise ClapviewError("snapshot needs --condition ID (or --quad ID,ID,ID,ID)")
    check_output_file(args.out)
    samples = _samples(args)
    if args.backend == "povray" and (args.antialias != defaults.ANTIALIAS
                                     or args.samples is not None):
        raise ClapviewError("--antialias and --samples are the GL renderer's: POV-Ray "
                            "traces with its own anti-aliasing")
    animations = _animations(args)
    time_s = offscreen.frame_time(args.frame, args.time, args.fps)
    if args.backend == "povray" and args.photodiode:
        raise ClapviewError("--photodiode is drawn by the GL renderer, not POV-Ray")
    offscreen.snapshot(animations, time_s, args.size, args.out, args.backend,
                       samples=samples, antialias=args.antialias, gl_backend=args.gl_backend,
                       photodiode_corner=args.photodiode, fps=args.fps)


def cmd_export(args):
    from clapview.apps import offscreen

    if not args.quad and not args.condition:
        raise ClapviewError("export needs --condition ID (or --quad ID,ID,ID,ID)")
    check_output_file(args.out)
    offscreen.check_video_size(args.size)  # before any work
    offscreen.encoder_settings(args.out, args.codec, args.crf, args.preset)
    if args.png_dir is not None:
        check_output_folder(args.png_dir, "--png-dir")
    samples = _samples(args)
    frames = offscreen.export(_animations(args), args.out, args.size, args.duration,
                              args.fps, args.png_dir, progress=not args.quiet,
                              samples=samples, antialias=args.antialias,
                              gl_backend=args.gl_backend, codec=args.codec, crf=args.crf,
                              preset=args.preset, photodiode_corner=args.photodiode)
    print(f"{args.out}: {frames} frames at {args.fps:g} fps")


def cmd_reference(args):
    from clapview.apps import offscreen
    from clapview.model import schedule

    check_output_folder(args.out)
    animations = _animations(args)
    total = schedule.frame_count(animations[0].duration_s, args.fps)
    first, last = args.frames
    frames = range(first, total if last is None else last)
    if not frames:
        raise ClapviewError(f"--frames {first}: holds no frame (the stimulus has {total})")
    rendered, skipped = offscreen.reference(animations, frames, args.out, args.size,
                                            args.fps, args.jobs, progress=not args.quiet)
    print(f"{args.out}: {rendered} frames traced, {skipped} already there")


def cmd_bench(args):
    from clapview.apps import offscreen

    four = offscreen.parse_quad(args.quad) if args.quad else None
    result = offscreen.bench(args.size, bool(four), args.frames, samples=_samples(args),
                             condition_ids=four, antialias=args.antialias,
                             gl_backend=args.gl_backend)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{result['renderer']}, {result['size']}{' 2x2' if args.quad else ''}, "
              f"{result['antialias_label']}, {result['frames']} frames: median "
              f"{result['frame_ms_median']:.2f} ms, p99 {result['frame_ms_p99']:.2f} ms, "
              f"max {result['frame_ms_max']:.2f} ms; CPU (all threads) median "
              f"{result['cpu_ms_median']:.2f} ms")


def cmd_play(args):
    from clapview.apps import offscreen, player

    options = player.PlayOptions(
        condition=args.condition, magnitude=args.magnitude,
        quad=tuple(offscreen.parse_quad(args.quad)) if args.quad else defaults.QUAD,
        start_in_quad=bool(args.quad), fullscreen=args.fullscreen, monitor=args.monitor,
        refresh_hz=args.refresh, duration_s=args.duration, frame_log=args.frame_log,
        blind=args.blind, force=args.force, size=args.size, samples=_samples(args),
        antialias=args.antialias, drop_threshold=args.drop_threshold,
        photodiode=args.photodiode)
    if args.frame_log is not None:
        check_output_file(args.frame_log, "--frame-log")
    player.play(options)


def cmd_experiment_run(args):
    from clapview.apps import experiment

    if args.simulate is None and args.speed is not None:
        raise ClapviewError("--speed shortens the presentations of a simulated participant "
                            "only: give --simulate SEED, or leave --speed out")
    options = experiment.SessionOptions(
        protocol=args.protocol, participant=args.participant, database=args.data,
        simulate=args.simulate, speed=1.0 if args.speed is None else args.speed,
        lang=args.lang, force_new_session=args.force_new_session, seed=args.seed,
        size=args.size, fullscreen=args.fullscreen, monitor=args.monitor,
        refresh_hz=args.refresh, force=args.force, take_over=args.take_over)
    answers = experiment.run(options)
    print(f"{args.participant}: session complete, {answers} answers in {args.data}")


def cmd_experiment_export(args):
    from clapview.experiment.reading import ReadOnlyDatabase, database_files

    check_input(args.db, "database")
    inputs = database_files(args.db)
    _check_out(args.out, inputs=inputs)
    participants = _beside(args.out, args.participants, "participants")
    presentations = _beside(args.out, args.presentations, "presentations")
    named = [p for p in (args.out, participants, presentations) if p not in (None, "-")]
    if len({Path(p).resolve() for p in named}) < len(named):
        raise ClapviewError("--out, --participants and --presentations name the same file")
    for path, option in ((participants, "--participants"),
                         (presentations, "--presentations")):
        if path is not None:
            check_output_file(path, option, inputs)
    db = ReadOnlyDatabase(args.db)
    try:
        shown = db.presentation_rows(args.include_simulated)
        rows = db.tidy_rows(args.include_simulated, shown)
        record = db.record_rows(args.include_simulated)
        left_out = 0 if args.include_simulated else db.simulated_sessions()
    finally:
        db.close()
    _write_output(args.out, _csv_bytes(["participant", "experiment", "magnitude", "condition",
                                        "phase", "item", "score"], rows))
    if participants is not None:
        _write_output(participants, _csv_bytes(["participant", "experiment", "field",
                                                "value"], record))
    if presentations is not None:
        _write_output(presentations, _csv_bytes(
            ["session", "participant", "experiment", "trial", "magnitude", "condition",
             "frames", "missed_refreshes", "dropped_frames", "flagged", "excluded"], shown))
    note = f"; {left_out} simulated session(s) left out (--include-simulated)" if left_out \
        else ""
    print(f"clapview: {args.out}: {len(rows)} rows{note}", file=sys.stderr)
    if participants is not None:
        print(f"clapview: {participants}: {len(record)} rows (the participant record)",
              file=sys.stderr)
    if presentations is not None:
        flagged, excluded = sum(r[-2] for r in shown), sum(r[-1] for r in shown)
        print(f"clapview: {presentations}: {len(shown)} presentations, {flagged} with dropped "
              f"frames, {excluded} excluded (their sheets left out: more dropped frames than "
              "the protocol's exclude_dropped_above)", file=sys.stderr)


def _beside(out, given, name):
    """A second table's path: the one given, else NAME-<name>.csv beside --out."""
    if given is not None or out in (None, "-"):
        return given
    return str(Path(out).with_name(f"{Path(out).stem}-{name}.csv"))


def _csv_bytes(header, rows):
    import csv

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue().encode()


def cmd_experiment_check(args):
    from clapview.experiment import protocol
    from clapview.experiment.runs import REVISION_SECONDS

    proto = protocol.load(args.protocol)
    plan = protocol.plan(proto, args.seed, args.participant_index)
    seconds = len(plan.trials) * proto.presentation_s
    report = {"protocol": proto.name, "experiment": proto.experiment,
              "presentation_s": proto.presentation_s, "blind": proto.blind,
              "order": proto.order, "seed": args.seed,
              "trials": [{"index": t.index, "magnitude": t.magnitude,
                          "condition": t.condition} for t in plan.trials],
              "quad": list(plan.quad), "record": [f.name for f in proto.record],
              "counterbalance": list(plan.blocks) if plan.blocks else None,
              "presentation_total_s": seconds,
              "revision_allowance_s": REVISION_SECONDS if proto.revision else 0}
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"{proto.name}: experiment {proto.experiment}, {len(plan.trials)} presentations of "
          f"{proto.presentation_s:g} s, {'blind' if proto.blind else 'labelled'}, "
          f"order {proto.order} (seed {args.seed})")
    print(f"participant record: {', '.join(report['record'])}")
    if plan.blocks:
        scheme, row = plan.blocks
        count = len(protocol.block_orders(scheme, len(proto.magnitudes)))
        print(f"blocks counterbalanced ({scheme}): participant {args.participant_index} takes "
              f"row {row} of {count}")
    for block in dict.fromkeys(t.magnitude for t in plan.trials):
        ids = [t.condition for t in plan.trials if t.magnitude == block]
        print(f"  {block}: {' '.join(ids)}")
    if plan.quad:
        print(f"  then all four in 2x2 (reading order): {' '.join(plan.quad)}, the sheets "
              "open to revise")
    total = seconds + report["revision_allowance_s"]
    print(f"presentations {seconds / 60:.1f} min"
          + (f", with the revision phase up to {total / 60:.1f} min" if plan.quad else "")
          + ", plus the sheets")


def cmd_experiment_status(args):
    from clapview.experiment.reading import ReadOnlyDatabase

    check_input(args.db, "database")
    db = ReadOnlyDatabase(args.db)
    try:
        sessions = db.status()
    finally:
        db.close()
    if args.json:
        print(json.dumps(sessions, indent=1))
        return
    if not sessions:
        print(f"{args.db}: no sessions")
    for s in sessions:
        state = "finished" if s["finished"] else "not finished"
        print(f"session {s['id']}: {s['participant']} ({s['protocol']}, experiment "
              f"{s['experiment']}{', simulated' if s['simulated'] else ''}): "
              f"{s['sheets_completed']} of {s['sheets_planned']} sheets, {state}; "
              f"{s['interrupted']} presentation(s) interrupted, {s['missed_refreshes']} "
              f"missed refreshes, {s['dropped_frames'] or 0} dropped frames; blocks {' '.join(s['blocks'])}"
              + (f" ({s['counterbalance'][0]} row {s['counterbalance'][1]})"
                 if s["counterbalance"] else "") + "; record: "
              + (", ".join(f"{k} {v}" for k, v in s["record"].items()) or "none"))


def cmd_analyze(args):
    from clapview.analysis import report

    results = report.analyze(args.inputs, args.out, args.factors, args.method, args.alpha,
                             args.include_simulated, args.lang, args.names)
    if args.json:
        print(json.dumps(results, indent=1))
    else:
        for r in results:
            significant = sum(c["significant"] for c in r["comparisons"])
            which = "pooled" if r["pooled"] else r["magnitude"] or ""
            print(f"experiment {r['experiment']} {which}".rstrip() + f": {r['n_sheets']} "
                  f"sheets, {r['n_factors']} factors, key pairs "
                  f"{', '.join(map(str, r['key_items']))}, {significant} of "
                  f"{len(r['comparisons'])} pairs significant")
        print(f"report: {args.out}/report.html")
