"""``shoulder-stability bag``: process, play, record, inspect and create ROS 2 bags without rosbag2.

    shoulder-stability bag process IN... -o OUT [--csv FILE] [--overwrite] [--jobs N]
                                 [--engine local|dask] [--scheduler tcp://HOST:8786]
    shoulder-stability bag play IN [--rate R] [--loop] [--start S] [--duration S] [--clock [HZ]]
    shoulder-stability bag record OUT --topics T... | --all [--duration S]
    shoulder-stability bag info IN...
    shoulder-stability bag from-motion OUT [--motion NAME | --motion-file FILE]

Exit status: 0 on success, 1 when a bag cannot be read, processed or written (one line on
stderr says why; for several bags: when at least one failed, the others complete and
OUT/summary.csv lists every bag), 2 for a bad option value, 130 when interrupted (no partial
output is left). See docs/bags.md.
"""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path

from ..interrupts import SignalStop

__all__ = ["add_parser", "run_process", "run_play", "run_record", "run_info", "run_from_motion"]

_PROG = "shoulder-stability bag"


def add_parser(subparsers) -> None:
    import argparse

    p = subparsers.add_parser("bag", help="process, play, record and inspect ROS 2 bags (no rosbag2 needed)",
                              description="Process recorded sessions offline, replay them live over DDS, "
                                          "record live topics, without ros2 bag. See docs/bags.md.")
    sub = p.add_subparsers(dest="bag_command", metavar="BAG_COMMAND")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    # -- process ------------------------------------------------------------------------------
    pp = sub.add_parser("process", help="run a bag's JointState samples through the estimator into a new bag",
                        description="Read ROS 2 bags (mcap or sqlite3), run the JointState samples through the "
                                    "same pipeline as the live stability_node and write a new bag with the input "
                                    "topics and every output topic of the node. Several bags (or a folder of bags) "
                                    "are processed in parallel, one output each, into the folder OUT.")
    pp.add_argument("inputs", nargs="+", metavar="IN", help="bag folder, .mcap/.db3 file, or folder of bags")
    pp.add_argument("-o", "--output", required=True, metavar="OUT",
                    help="output bag (one input bag) or folder of output bags (several)")
    pp.add_argument("--topic", default="/joint_states", help="JointState topic (default /joint_states)")
    pp.add_argument("--hand-load-topic", default="/hand_load",
                    help="std_msgs/Float64 hand-load topic [kg], used when present (default /hand_load)")
    pp.add_argument("--wrench-topic", default="/interaction_wrench",
                    help="geometry_msgs/WrenchStamped interaction-wrench topic, used when present "
                         "(default /interaction_wrench)")
    pp.add_argument("--csv", metavar="FILE", default=None,
                    help="also write the per-sample table (a folder of <bag>.csv for several bags)")
    pp.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    pp.add_argument("--skip-corrupt", action="store_true",
                    help="read an mcap input chunk by chunk and process the readable chunks of a damaged file "
                         "(the summary names what was skipped); without it a damaged file is refused")
    way = pp.add_mutually_exclusive_group()
    way.add_argument("--batch", dest="batch", action="store_true", default=True,
                     help="solve the samples in chunks through the model's batch path (the default): the node's "
                          "outputs to rounding (1e-9 of each field's scale; see docs/bags.md), several times faster")
    way.add_argument("--per-sample", dest="batch", action="store_false",
                     help="solve the samples one by one, as the node does: its outputs bit for bit, slower")
    pp.add_argument("--chunk", type=int, default=None, metavar="N",
                    help="samples per chunk of the batch path (default 1024; memory grows with it, not with the bag)")
    pp.add_argument("--pipeline", choices=("auto", "on", "off"), default="auto",
                    help="solve the chunks in a second process while this one reads and writes (same outputs, "
                         "two cores): auto (default) for one bag of at least 50000 samples when two CPUs are free")
    node = pp.add_argument_group(
        "estimator settings", "The live node's parameters, so that the results equal the node's: a parameters "
        "file first, then the options below, then --set. Unset ones take the node's defaults.")
    node.add_argument("--params-file", metavar="FILE", default=None,
                      help="the stability_node parameters file used live (ros__parameters of stability_node)")
    node.add_argument("--config", metavar="FILE", default=None,
                      help="model file (parameter model_config; default: the preset's)")
    node.add_argument("--preset", metavar="NAME", default=None,
                      help="named model file of the package when --config is not given: default or paper "
                           "(parameter preset; default: default)")
    node.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                      help="any stability_node parameter, e.g. --set body_mass_kg=80.0 (repeatable)")
    node.add_argument("--joint-names", nargs=3, metavar=("PLANE", "ELEVATION", "AXIAL"), default=None,
                      help="joint names of the humerothoracic angles (parameter joint_names)")
    node.add_argument("--frame-id", default=None, help="frame_id of the outputs (parameter frame_id; glenoid)")
    node.add_argument("--wrench-frame", default=None,
                      help="the only frame_id accepted for interaction wrenches (parameter wrench_frame_id; humerus)")
    node.add_argument("--aux-timeout", type=float, default=None, metavar="S",
                      help="a hand load or wrench older than this lapses to zero (parameter load_timeout_s; 0.5)")
    node.add_argument("--marker-rate", type=float, default=None, metavar="HZ",
                      help="marker rate in sample time, 0 for none (parameter marker_rate_hz; 30)")
    pp.add_argument("--namespace", default="", help="namespace the node ran in: prefixes the output topics")
    pp.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="output storage (default mcap)")
    pp.add_argument("--bag-version", type=int, choices=(8, 9), default=8,
                    help="rosbag2 metadata version of the output (default 8, read by ROS 2 Jazzy and later)")
    pp.add_argument("--jobs", type=int, default=None, metavar="N",
                    help="worker processes for several bags on this machine (default: one per CPU)")
    eng = pp.add_argument_group(
        "archives", "Several bags (or a folder of bags) are an archive: one task per bag, a bag that fails does "
        "not stop the others, a rerun skips the bags whose outputs are complete (--overwrite redoes them), and "
        "OUT/summary.csv gets one row per bag. See docs/bags.md.")
    eng.add_argument("--engine", choices=("local", "dask"), default=None,
                     help="local: worker processes of this machine (default); dask: dask.distributed, a "
                          "LocalCluster of --jobs worker processes, or the cluster of --scheduler "
                          "(pip install 'shoulder_ros[cluster]')")
    eng.add_argument("--scheduler", metavar="ADDRESS", default=None,
                     help="address of a running Dask scheduler, e.g. tcp://HOST:8786 (started with `dask "
                          "scheduler`, workers with `dask worker tcp://HOST:8786`); implies --engine dask")
    eng.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                     help="give up reaching the --scheduler after this long [s] (default 5)")
    prog = pp.add_mutually_exclusive_group()
    prog.add_argument("--progress", dest="progress", action="store_true", default=None,
                      help="show a progress bar on stderr (default: when stderr is a terminal)")
    prog.add_argument("--no-progress", dest="progress", action="store_false", help="never show the progress bar")
    pp.add_argument("--json", action="store_true", help="print the summaries as JSON on stdout")
    pp.set_defaults(func=run_process)

    # -- play ---------------------------------------------------------------------------------
    pl = sub.add_parser("play", help="republish a bag live over DDS, paced by its timestamps",
                        description="Republish a bag's topics live (raw CDR bytes with publishers of the recorded "
                                    "types), paced by the recorded log times: a pip-only ros2 bag play.",
                        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    pl.add_argument("input", metavar="IN", help="bag folder or .mcap/.db3 file")
    pl.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    pl.add_argument("--loop", action="store_true", help="play again and again until stopped")
    pl.add_argument("--start", type=float, default=0.0, metavar="S", help="start this far into the bag [s]")
    pl.add_argument("--duration", type=float, default=None, metavar="S", help="play this much bag time [s]")
    pl.add_argument("--clock", type=float, nargs="?", const=100.0, default=None, metavar="HZ",
                    help="publish the bag time on /clock (at HZ, default 100) for nodes with use_sim_time")
    pl.add_argument("--topics", nargs="+", default=[], metavar="T", help="play only these topics")
    pl.add_argument("--exclude", nargs="+", default=[], metavar="T", help="do not play these topics")
    pl.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO", help="publish FROM under the name TO")
    pl.add_argument("--delay", type=float, default=0.0, metavar="S",
                    help="wait before the first message (lets subscribers discover the publishers) [s]")
    pl.add_argument("--wait-for", nargs="+", default=[], metavar="T",
                    help="before playing, wait until these topics have a subscriber that is not a recorder, and "
                         "every subscriber listed on them has matched")
    pl.add_argument("--wait-for-node", nargs="+", default=[], metavar="NODE",
                    help="before playing, wait until these nodes are up with their subscriptions to the played "
                         "topics matched (e.g. stability_node or /ns/stability_node)")
    pl.add_argument("--wait-timeout", type=float, default=30.0, metavar="S", help="limit of --wait-for [s]")
    pl.add_argument("--depth", type=int, default=100, help="publisher queue depth")
    pl.add_argument("--quiet", action="store_true", help="no summary at the end")
    pl.set_defaults(func=run_play)

    # -- record -------------------------------------------------------------------------------
    rc = sub.add_parser("record", help="record live topics into a bag",
                        description="Record live topics (raw CDR bytes) into a ROS 2 bag with rosbags; Ctrl-C or "
                                    "SIGTERM stops cleanly with a valid bag.",
                        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    rc.add_argument("output", metavar="OUT", help="bag folder to create")
    which = rc.add_mutually_exclusive_group(required=True)
    which.add_argument("--topics", nargs="+", default=[], metavar="T", help="topics to record")
    which.add_argument("--all", dest="all_topics", action="store_true", help="record every topic that appears")
    rc.add_argument("--exclude", nargs="+", default=[], metavar="T", help="never record these topics")
    rc.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="storage of the bag")
    rc.add_argument("--bag-version", type=int, choices=(8, 9), default=8, help="rosbag2 metadata version")
    rc.add_argument("--duration", type=float, default=None, metavar="S", help="stop after this long [s]")
    rc.add_argument("--max-messages", type=int, default=None, metavar="N", help="stop after N messages")
    rc.add_argument("--depth", type=int, default=1000, help="subscription queue depth")
    rc.add_argument("--flush-interval", type=float, default=0.25, metavar="S",
                    help="mcap: write the received messages out as a chunk at least this often (at most 0.5 s), "
                         "so that a recorder killed outright loses at most this much")
    rc.set_defaults(func=run_record)

    # -- info ---------------------------------------------------------------------------------
    inf = sub.add_parser("info", help="show what bags hold (topics, types, counts, time span)",
                         description="Show the storage, metadata version, message count, start and end (ISO 8601 "
                                     "UTC and log time in seconds), duration (seconds and ISO 8601) and the topics "
                                     "with their types and counts. An mcap recording that was killed (no footer, "
                                     "no metadata.yaml) is read from its complete chunks, and says so.")
    inf.add_argument("inputs", nargs="+", metavar="IN", help="bag folders or .mcap/.db3 files")
    inf.add_argument("--json", action="store_true",
                     help="print as JSON (times in ns and ISO 8601, duration in s)")
    inf.add_argument("--skip-corrupt", action="store_true",
                     help="read an mcap file chunk by chunk and show what its readable chunks hold "
                          "(without it a damaged file is refused, naming the damage)")
    inf.set_defaults(func=run_info)

    # -- from-motion --------------------------------------------------------------------------
    fm = sub.add_parser("from-motion", help="write a JointState bag of a built-in motion or a motion file",
                        description="Write a bag of sensor_msgs/JointState samples (the three humerothoracic "
                                    "angles in rad, stamped from the motion's time) of a built-in motion or of a "
                                    "motion file (.csv, OpenSim .mot/.sto, .c3d, .trc; docs/inputs.md), e.g. to try "
                                    "bag process or bag play. OUT ending in .mcap is written as that one mcap file; "
                                    "any other OUT is a rosbag2 bag folder.",
                        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    fm.add_argument("output", metavar="OUT", help="bag to create: a file NAME.mcap, or a bag folder")
    src = fm.add_mutually_exclusive_group()
    src.add_argument("--motion", default="abduction_external_rotation",
                     help="built-in motion name (abduction, abduction_external_rotation)")
    src.add_argument("--motion-file", "--motion-csv", dest="motion_file", metavar="FILE", default=None,
                     help="motion file, by extension, read as simulate --input reads it: .csv (time, "
                          "plane_of_elevation, elevation, axial_rotation; degrees and seconds unless a column's "
                          "suffix says otherwise: _rad, _ms), .mot/.sto (OpenSim coordinates; a tracked scapula "
                          "is replaced by the node's rhythm), .c3d/.trc (markers)")
    fm.add_argument("--marker", action="append", default=None, metavar="NAME=LABEL",
                    help=".c3d/.trc: the file's label of a marker the reader uses, e.g. --marker IJ=CLAV; repeatable")
    fm.add_argument("--side", choices=("right", "left"), default="right",
                    help=".c3d/.trc: the recorded arm")
    fm.add_argument("--elbow", choices=("auto", "input", "extended"), default="auto",
                    help="the motion file's elbow flexion (.csv column elbow_flexion, OpenSim coordinate "
                         "elbow_flexion), written as a fourth joint --elbow-joint-name: auto, when the file has "
                         "it; input, required; extended, not written")
    fm.add_argument("--elbow-joint-name", default="elbow_flexion", metavar="NAME",
                    help="JointState name of the elbow flexion [rad]; give the node or bag process the same "
                         "elbow_joint_name (--set elbow_joint_name=NAME) to use it")
    fm.add_argument("--duration", type=float, default=10.0, metavar="S", help="built-in motion duration [s]")
    fm.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="built-in motion sample rate [Hz]")
    fm.add_argument("--topic", default="/joint_states", help="topic of the JointState samples")
    fm.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="storage of the bag")
    fm.add_argument("--bag-version", type=int, choices=(8, 9), default=8,
                    help="rosbag2 metadata version (8: read by ROS 2 Jazzy and later)")
    fm.add_argument("--overwrite", action="store_true", help="replace an existing bag OUT")
    fm.set_defaults(func=run_from_motion)


# -- shared pieces -----------------------------------------------------------------------------
def _error(command: str, message: str, code: int = 1) -> int:
    print(f"{_PROG} {command}: error: {message}", file=sys.stderr)
    return code


def _overrides(items) -> dict:
    """``--set NAME=VALUE`` items: VALUE read as YAML, typed as ``ros2 run ... -p NAME:=VALUE`` types it."""
    from ..model.validation import ConfigError, load_yaml_text, quote

    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--set expects NAME=VALUE, got {quote(item)}")
        try:
            out[name.strip()] = load_yaml_text(value, f"--set {name.strip()} value")
        except ConfigError as err:
            raise ValueError(f"--set {name.strip()}: cannot parse value {quote(value)} ({err})") from err
    return out


# -- process -----------------------------------------------------------------------------------
def _node_parameters(args) -> dict:
    """stability_node parameter values: the parameters file, then the options, then --set."""
    values = {}
    if args.params_file:
        from ..runtime import node_parameters_from_file

        values.update(node_parameters_from_file(args.params_file))
    for name, value in (("model_config", args.config), ("preset", args.preset),
                        ("joint_names", list(args.joint_names) if args.joint_names else None),
                        ("frame_id", args.frame_id), ("wrench_frame_id", args.wrench_frame),
                        ("load_timeout_s", args.aux_timeout), ("marker_rate_hz", args.marker_rate)):
        if value is not None:
            values[name] = value
    values.update(_overrides(args.overrides))
    return values


def run_process(args) -> int:
    from ..bag.errors import BagError
    from ..bag.process import ProcessOptions, plan_jobs, process_bag

    try:
        opts = ProcessOptions(joint_topic=args.topic, hand_load_topic=args.hand_load_topic,
                              wrench_topic=args.wrench_topic, parameters=_node_parameters(args),
                              namespace=args.namespace, storage=args.storage, version=args.bag_version,
                              overwrite=args.overwrite, skip_corrupt=args.skip_corrupt, batch=args.batch,
                              pipeline={"auto": None, "on": True, "off": False}[args.pipeline],
                              **({} if args.chunk is None else {"chunk_samples": args.chunk})).validated()
        if args.chunk is not None and not args.batch:
            raise ValueError("--chunk sets the chunks of the batch path; --per-sample has none")
        if args.pipeline == "on" and not args.batch:
            raise ValueError("--pipeline solves the chunks of the batch path; --per-sample has none")
        if args.jobs is not None and args.jobs < 1:
            raise ValueError(f"--jobs must be a positive integer, got {args.jobs}")
        if args.scheduler is not None and args.engine == "local":
            raise ValueError("--scheduler needs --engine dask (the local engine uses this machine's processes)")
        if args.scheduler is not None and args.jobs is not None:
            raise ValueError("--jobs sets the workers of a local run; with --scheduler the cluster's workers are used")
        if not 0 < args.connect_timeout <= 3600:
            raise ValueError(f"--connect-timeout must be a positive number of seconds, got {args.connect_timeout:g}")
        jobs, several = plan_jobs(args.inputs, args.output, args.csv)
        if not several and (args.engine == "dask" or args.scheduler):
            raise ValueError("--engine dask processes an archive: a folder of bags or several bags "
                             "(one bag runs in this process without it)")
    except BagError as err:
        return _error("process", str(err))
    except ValueError as err:
        return _error("process", str(err), 2)
    show = sys.stderr.isatty() if args.progress is None else args.progress
    summaries = []
    if not several:
        from ..progress import Progress

        job = jobs[0]
        bar = Progress(None, desc=job.input.name, unit="msg", enabled=bool(show))
        try:
            with SignalStop() as stop:  # also when the signal's exception is swallowed (interrupts.py)
                summary = process_bag(job.input, job.output, opts, csv=job.csv,
                                      progress=bar.at if show else None, should_stop=stop)
        except KeyboardInterrupt:
            bar.close()  # before the message, which is not written on the bar's line
            print(f"{_PROG} process: interrupted; nothing written to {job.output}", file=sys.stderr)
            return 130
        except BagError as err:
            bar.close()
            return _error("process", str(err))
        except ValueError as err:  # a model setting (ConfigError)
            bar.close()
            return _error("process", str(err), 2)
        bar.close()
        summaries.append(summary)
        _print_summaries(summaries, args.json)
        return 0

    return _run_archive(args, opts, jobs)


def _run_archive(args, opts, jobs) -> int:
    """Several bags: one task each on the chosen engine, OUT/summary.csv, skipped complete bags."""
    from ..bag.archive import SUMMARY_NAME, ArchiveError, run_archive
    from ..bag.errors import BagError
    from ..progress import Progress, progress

    engine = args.engine or ("dask" if args.scheduler else "local")
    try:  # a bad model setting is the same for every bag: said once, before any task
        from ..runtime import model_from_parameters

        model_from_parameters(opts.parameters)
    except ValueError as err:
        return _error("process", str(err), 2)
    out_dir = Path(args.output)
    if out_dir.exists() and not out_dir.is_dir():
        return _error("process", f"output {out_dir} must be a folder when processing several bags")
    csv_dir = Path(args.csv) if args.csv else None
    if csv_dir is not None and csv_dir.resolve() == out_dir.resolve() and any(j.output.name == "summary" for j in jobs):
        return _error("process", f"a bag named summary would write its table over {out_dir / SUMMARY_NAME}; "
                                 "give --csv another folder", 2)
    created = [d for d in {out_dir, csv_dir} if d is not None and not d.exists()]
    shown = args.progress if args.progress is not None else None
    bar = (Progress(len(jobs), desc="bags", unit="bag", enabled=True) if shown
           else progress(len(jobs), desc="bags", unit="bag", quiet=shown is False))
    counts = {"ok": 0, "failed": 0, "skipped": 0}
    summaries = []

    def say(line, stream):
        if bar.drawn:
            from tqdm import tqdm

            tqdm.write(line, file=stream)
        else:
            print(line, file=stream, flush=True)

    def on_done(result):
        counts[result.status] += 1
        bar.update(1)
        if result.status == "failed":
            say(f"{_PROG} process: error: {result.error}", sys.stderr)
        elif result.summary is not None:
            summaries.append(result.summary)
            if not args.json:
                say("\n".join(result.summary.lines() + ["  " + result.line()]), sys.stdout)
        elif not args.json:
            say(result.line(), sys.stdout)

    try:
        with SignalStop() as stop:
            run_archive(jobs, opts, engine=engine, workers=args.jobs, scheduler=args.scheduler,
                        connect_timeout_s=args.connect_timeout, overwrite=args.overwrite,
                        summary=out_dir / SUMMARY_NAME, on_done=on_done, should_stop=stop)
    except KeyboardInterrupt:
        bar.close()
        _remove_if_empty(created)
        print(f"{_PROG} process: interrupted; unfinished bags left no output", file=sys.stderr)
        return 130
    except ArchiveError as err:
        bar.close()
        _remove_if_empty(created)
        return _error("process", str(err))
    except ValueError as err:
        bar.close()
        _remove_if_empty(created)
        return _error("process", str(err), 2)
    except BagError as err:  # the summary table could not be written
        bar.close()
        return _error("process", str(err))
    bar.close()
    _remove_if_empty(created)
    if args.json:
        _print_summaries(summaries, True)
    print(f"{counts['ok']} of {len(jobs)} bags processed"
          + (f", {counts['skipped']} skipped (complete outputs exist)" if counts["skipped"] else "")
          + (f", {counts['failed']} failed" if counts["failed"] else "")
          + f"; summary in {out_dir / SUMMARY_NAME}", file=sys.stderr)
    return 1 if counts["failed"] else 0


def _remove_if_empty(folders):
    for d in folders:
        with contextlib.suppress(OSError):
            d.rmdir()  # only succeeds when empty


def _print_summaries(summaries, as_json: bool):
    if as_json:
        print(json.dumps([s.as_dict() for s in summaries], indent=2, default=str))
    else:
        for s in summaries:
            print("\n".join(s.lines()))


# -- play --------------------------------------------------------------------------------------
def run_play(args) -> int:
    from ..bag.errors import BagError
    from ..bag.play import PlayOptions, play
    from ..model.validation import quote

    try:
        remap = {}
        for item in args.remap:
            a, sep, b = item.partition(":=")
            if not sep:
                raise ValueError(f"--remap expects FROM:=TO, got {quote(item)}")
            remap[a] = b
        opts = PlayOptions(rate=args.rate, loop=args.loop, start_s=args.start, duration_s=args.duration,
                           clock=args.clock is not None, clock_hz=args.clock if args.clock is not None else 100.0,
                           topics=tuple(args.topics), exclude=tuple(args.exclude), remap=remap,
                           delay_s=args.delay, wait_for=tuple(args.wait_for),
                           wait_for_nodes=tuple(args.wait_for_node), wait_timeout_s=args.wait_timeout,
                           depth=args.depth).validated()
    except ValueError as err:
        return _error("play", str(err), 2)
    try:
        with SignalStop() as stop:
            summary = play(args.input, opts, should_stop=stop)
    except BagError as err:
        return _error("play", str(err))
    if not args.quiet:
        print("\n".join(summary.lines()), file=sys.stderr)
    return 130 if summary.interrupted else 0


# -- record ------------------------------------------------------------------------------------
def run_record(args) -> int:
    from ..bag.errors import BagError
    from ..bag.record import RecordOptions, record

    try:
        opts = RecordOptions(topics=tuple(args.topics), all_topics=args.all_topics, exclude=tuple(args.exclude),
                             storage=args.storage, version=args.bag_version, duration_s=args.duration,
                             max_messages=args.max_messages, depth=args.depth,
                             flush_interval_s=args.flush_interval).validated()
    except ValueError as err:
        return _error("record", str(err), 2)
    try:
        summary = record(args.output, opts)
    except BagError as err:
        return _error("record", str(err))
    print("\n".join(summary.lines()), file=sys.stderr)
    return 0


# -- info --------------------------------------------------------------------------------------
def run_info(args) -> int:
    from ..bag.errors import BagError
    from ..bag.reader import bag_info

    infos, code = [], 0
    for path in args.inputs:
        try:
            infos.append(bag_info(path, skip_corrupt=args.skip_corrupt))
        except BagError as err:
            code = _error("info", str(err))
    if args.json:
        print(json.dumps([{"path": str(i.path), "storage": i.storage, "version": i.version,
                           "message_count": i.message_count, "start_ns": i.start_ns, "end_ns": i.end_ns,
                           "start": i.start_iso, "end": i.end_iso, "duration_s": i.duration_s,
                           "recovered": i.recovery,
                           "topics": [{"name": t.name, "type": t.msgtype, "count": t.count} for t in i.topics]}
                          for i in infos], indent=2))
    else:
        print("\n\n".join("\n".join(i.lines()) for i in infos))
    return code


# -- from-motion -------------------------------------------------------------------------------
def run_from_motion(args) -> int:
    from ..bag.errors import BagError
    from ..bag.motion import write_motion_bag
    from ..motion_files import parse_marker_map
    from ..motions import builtin_motion, read_motion

    import numpy as np

    from ..model.stream import DEFAULT_JOINT_NAMES

    note = ""
    names = list(DEFAULT_JOINT_NAMES)
    try:
        if args.marker and not args.motion_file:
            return _error("from-motion", "--marker applies to --motion-file with a .c3d or .trc file", 2)
        elbow_name = args.elbow_joint_name
        if not elbow_name or elbow_name != elbow_name.strip() or elbow_name in names:
            return _error("from-motion", f"--elbow-joint-name must be a joint name without spaces at the ends, other "
                                         f"than {', '.join(names)}, got {elbow_name!r}", 2)
        if args.motion_file:
            mf = read_motion(args.motion_file, markers=parse_marker_map(args.marker), side=args.side,
                             elbow=args.elbow)
            t, q = mf.t, mf.humerothoracic()
            if mf.scapula is not None:
                note = ("; the file's tracked scapula is not carried by JointState: the node's rhythm places it "
                        "(simulate --input uses the tracked scapula)")
            if mf.elbow is not None:
                q = np.column_stack([q, mf.elbow])
                names.append(elbow_name)
                note += (f"; the elbow flexion as joint {elbow_name} (bag process --set elbow_joint_name="
                         f"{elbow_name}, or the node's elbow_joint_name, uses it)")
        else:
            if args.elbow == "input":
                return _error("from-motion", "--elbow input needs a --motion-file with an elbow flexion (a built-in "
                                             "motion keeps the elbow extended)", 2)
            t, q = builtin_motion(args.motion, duration=args.duration, rate_hz=args.rate)
        n = write_motion_bag(args.output, t, q, topic=args.topic, joint_names=names, storage=args.storage,
                             version=args.bag_version, overwrite=args.overwrite)
    except BagError as err:
        return _error("from-motion", str(err))
    except (ValueError, OSError) as err:
        return _error("from-motion", str(err), 2)
    print(f"wrote {n} JointState samples ({t[-1] - t[0]:.3f} s) on {args.topic} to {args.output}{note}",
          file=sys.stderr)
    return 0
