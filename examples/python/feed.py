#!/usr/bin/env python3
"""Publish a regimewatch stream from Python: the days (steps) or episodes of an exported dataset.

    python3 examples/python/feed.py --service como --data DIR
    python3 examples/python/feed.py --service como --data fixtures/como/daily.csv

DIR is a folder written by `regimewatch export` (states.npy, actions.npy, reward_features.npy,
episodes.npy, stream.json). Given a CSV file instead (a Lake Como daily table, a ResOpsUS file),
this script first runs `regimewatch export` on it (the binary from --regimewatch, $REGIMEWATCH or
PATH): the features come from the Rust pipelines, never from a second copy in Python.

The wire format is regimewatch's (src/transport/payload.rs, decl.rs, service.rs): an iceoryx2
publish-subscribe service with payload `[f64]` and the `#[repr(C)]` user header
`regimewatch::SampleHeader/1` (80 bytes), declared by the service attributes `regimewatch.*`.
See examples/python/README.md. Needs `pip install iceoryx2==0.10.0 numpy`.
"""

import argparse
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

# ------------------------------------------------------------------------------------------
# The wire format (must match src/transport/payload.rs, decl.rs and service.rs exactly)

HEADER_TYPE_NAME = "regimewatch::SampleHeader/1"
END_OF_EPISODE = 1
END_OF_STREAM = 2
LABEL_BYTES = 32
FORMAT = "1"
# service.rs: the QoS every regimewatch stream is created and opened with
SUBSCRIBER_BUFFER = 1024
MAX_SUBSCRIBERS = 4
MAX_PUBLISHERS = 2
# events.rs: NAME/events, where the monitor acknowledges the end of the stream
EVENT_BUFFER = 256
EVENT_HISTORY = 64
KEYS = (
    "regimewatch.format",
    "regimewatch.state_dim",
    "regimewatch.actions",
    "regimewatch.n_features",
    "regimewatch.gamma",
)
KEY_FEATURE_NAMES = "regimewatch.feature_names"
# position.rs: NAME/position, where the consumer stands (for resuming by itself)
POSITION_TYPE_NAME = "regimewatch::Position/1"
EXPORT_FILES = ("states.npy", "actions.npy", "reward_features.npy", "episodes.npy", "stream.json")


class SampleHeader(ctypes.Structure):
    """`SampleHeader` of src/transport/payload.rs: #[repr(C)], 80 bytes, aligned to 8."""

    _fields_ = [
        ("stream_id", ctypes.c_uint64),
        ("seq", ctypes.c_uint64),
        ("episode", ctypes.c_uint64),
        ("source_ts_ns", ctypes.c_uint64),
        ("step", ctypes.c_uint32),
        ("n_steps", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("width", ctypes.c_uint32),
        ("label", ctypes.c_uint8 * LABEL_BYTES),
    ]

    @staticmethod
    def type_name():
        """The name iceoryx2 compares with the Rust `#[type_name(...)]`."""
        return HEADER_TYPE_NAME


class Position(ctypes.Structure):
    """`Position` of src/transport/position.rs: #[repr(C)], 40 bytes, aligned to 8."""

    _fields_ = [
        ("stream_id", ctypes.c_uint64),
        ("instance", ctypes.c_uint64),
        ("next_seq", ctypes.c_uint64),
        ("decided_seq", ctypes.c_uint64),
        ("flags", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        return POSITION_TYPE_NAME


def stream_id(service):
    """64-bit FNV-1a of the service name's UTF-8 bytes (payload.rs `stream_id`)."""
    h = 0xCBF29CE484222325
    for b in service.encode("utf-8"):
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def encode_label(label):
    """The label as the zero-padded header field; too long or with NUL is an error."""
    b = label.encode("utf-8")
    if len(b) > LABEL_BYTES or b"\0" in b:
        raise Failure(
            f"episode label {label!r} is {len(b)} bytes; the stream header holds labels of at "
            f"most {LABEL_BYTES} bytes without NUL"
        )
    return (ctypes.c_uint8 * LABEL_BYTES)(*b.ljust(LABEL_BYTES, b"\0"))


class Failure(Exception):
    """An error reported as `error: ...` on stderr, exit status 1."""


# ------------------------------------------------------------------------------------------
# The data: an exported folder (or a CSV file exported on the fly)


def find_regimewatch(flag):
    for cand in (flag, os.environ.get("REGIMEWATCH"), shutil.which("regimewatch")):
        if cand:
            return cand
    here = os.path.dirname(os.path.abspath(__file__))
    built = os.path.join(here, "..", "..", "target", "release", "regimewatch")
    if os.path.isfile(built):
        return built
    return None


def export_csv(path, binary_flag, tmp):
    """Runs `regimewatch export` on a CSV file into `tmp`; a ResOpsUS file (header starting
    with `date,storage`) goes through --resops, anything else through --data."""
    binary = find_regimewatch(binary_flag)
    if binary is None:
        raise Failure(
            f"{path} is a file: it must be exported first (`regimewatch export --data {path} "
            f"--out DIR`, then --data DIR), and no regimewatch binary was found "
            f"(give --regimewatch PATH or set $REGIMEWATCH)"
        )
    with open(path, "r", encoding="utf-8", errors="replace") as f:
        first = f.readline().strip().lower()
    flag = "--resops" if first.startswith("date,") and "storage" in first else "--data"
    out = os.path.join(tmp, "export")
    r = subprocess.run([binary, "export", flag, path, "--out", out], capture_output=True, text=True)
    sys.stderr.write(r.stderr)
    if r.returncode != 0:
        raise Failure(f"`{binary} export {flag} {path}` failed (status {r.returncode})")
    return out


def load(folder):
    """The exported dataset: (meta, rows, episode_ranges), rows = (N, width) float64 in C order,
    each row `state | action | features` exactly as the Rust publisher writes it."""
    import numpy as np

    missing = [f for f in EXPORT_FILES if not os.path.isfile(os.path.join(folder, f))]
    if missing:
        raise Failure(
            f"{folder}: missing {', '.join(missing)} (expected a folder written by "
            f"`regimewatch export`, or a CSV file)"
        )
    meta_path = os.path.join(folder, "stream.json")
    try:
        with open(meta_path, encoding="utf-8") as f:
            meta = json.load(f)
    except (OSError, ValueError) as e:
        raise Failure(f"{meta_path}: cannot read ({e})")
    for k in ("format", "state_dim", "action_width", "n_features", "width", "labels",
              "episode_lengths", "attributes", "header"):
        if k not in meta:
            raise Failure(f"{meta_path}: no field {k!r} (written by another regimewatch version?)")
    if meta["format"] != FORMAT:
        raise Failure(f"{meta_path}: stream format {meta['format']}, this script writes {FORMAT}")
    h = meta["header"]
    if (h.get("type_name"), h.get("size"), h.get("alignment")) != (
        HEADER_TYPE_NAME, ctypes.sizeof(SampleHeader), ctypes.alignment(SampleHeader)
    ):
        raise Failure(
            f"{meta_path}: the Rust header is {h.get('type_name')} ({h.get('size')} bytes, "
            f"align {h.get('alignment')}), this script's is {HEADER_TYPE_NAME} "
            f"({ctypes.sizeof(SampleHeader)} bytes, align {ctypes.alignment(SampleHeader)})"
        )
    ds, da, q = meta["state_dim"], meta["action_width"], meta["n_features"]

    def arr(name, cols):
        p = os.path.join(folder, name)
        try:
            a = np.load(p, allow_pickle=False)
        except Exception as e:  # noqa: BLE001 - any numpy failure is a bad file
            raise Failure(f"{p}: cannot read ({e})")
        if a.ndim == 1:
            a = a.reshape(-1, 1)
        if a.ndim != 2 or (cols is not None and a.shape[1] != cols):
            raise Failure(f"{p}: shape {a.shape} (expected (N, {cols}) from stream.json)")
        return a

    states = arr("states.npy", ds)
    actions = arr("actions.npy", da)
    features = arr("reward_features.npy", q)
    episodes = arr("episodes.npy", 1)[:, 0]
    n = states.shape[0]
    for name, a in (("actions.npy", actions), ("reward_features.npy", features),
                    ("episodes.npy", episodes)):
        if a.shape[0] != n:
            raise Failure(f"{os.path.join(folder, name)}: {a.shape[0]} rows, states.npy has {n}")
    lengths = list(meta["episode_lengths"])
    if sum(lengths) != n or len(lengths) != len(meta["labels"]):
        raise Failure(
            f"{meta_path}: {len(lengths)} episodes of {sum(lengths)} steps and "
            f"{len(meta['labels'])} labels, but the arrays have {n} rows"
        )
    ranges, start = [], 0
    for e, length in enumerate(lengths):
        if length < 1 or not (episodes[start:start + length] == e).all():
            raise Failure(
                f"{os.path.join(folder, 'episodes.npy')}: rows {start}..{start + length} "
                f"are not all episode {e} (as stream.json's episode_lengths say)"
            )
        ranges.append((start, start + length))
        start += length
    rows = np.ascontiguousarray(
        np.hstack([states.astype("<f8"), actions.astype("<f8"), features.astype("<f8")]),
        dtype="<f8",
    )
    if rows.shape[1] != meta["width"]:
        raise Failure(f"{meta_path}: width {meta['width']}, but the arrays give {rows.shape[1]}")
    bad = ~np.isfinite(rows)
    if bad.any():
        r, c = map(int, np.argwhere(bad)[0])
        raise Failure(f"{folder}: row {r}, column {c} is {rows[r, c]} (expected a finite number)")
    return meta, rows, ranges


# ------------------------------------------------------------------------------------------
# iceoryx2


def iox2_config(iox2):
    path = os.environ.get("REGIMEWATCH_IOX2_CONFIG")
    if path:
        try:
            return iox2.config.from_file(iox2.FilePath.new(path))
        except Exception as e:  # noqa: BLE001
            raise Failure(f"cannot read iceoryx2 config {path}: {e!r}")
    return iox2.config.default()


def stream_builder(iox2, node, name):
    """service.rs `builder`: the same payload, header and QoS, or iceoryx2 refuses to open."""
    return (
        node.service_builder(name)
        .publish_subscribe(iox2.Slice[ctypes.c_double])
        .user_header(SampleHeader)
        .enable_safe_overflow(False)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(MAX_PUBLISHERS)
        .history_size(0)
    )


def declared(service):
    """The attributes of an existing service as {key: value}."""
    out = {}
    for attr in service.attributes.values:
        out.setdefault(attr.key.to_string(), attr.value.to_string())
    return out


def describe(attrs):
    return (f"ds={attrs.get('regimewatch.state_dim')}, actions {attrs.get('regimewatch.actions')}, "
            f"q={attrs.get('regimewatch.n_features')}, gamma={attrs.get('regimewatch.gamma')}")


def create_or_open(iox2, node, service, meta, source):
    """service.rs `create_or_open`: open and check the declaration, or create declaring it."""
    name = iox2.ServiceName.new(service)
    ours = meta["attributes"]
    for _ in range(50):
        try:
            s = stream_builder(iox2, node, name).open()
            theirs = declared(s)
            if theirs.get("regimewatch.format") is None:
                raise Failure(f"service '{service}' declares no attribute regimewatch.format: "
                              f"it is not a regimewatch stream")
            same = all(theirs.get(k) == ours[k] for k in KEYS if k != "regimewatch.gamma")
            try:
                same = same and float(theirs.get("regimewatch.gamma")) == float(
                    ours["regimewatch.gamma"])
            except (TypeError, ValueError):
                same = False
            if not same:
                raise Failure(
                    f"dimension mismatch on stream '{service}': the stream declares "
                    f"{describe(theirs)} but {source} has {describe(ours)}"
                )
            return s
        except iox2.PublishSubscribeOpenError as e:
            why = str(e)
            if why in ("IsMarkedForDestruction", "ServiceInCorruptedState", "HangsInCreation"):
                time.sleep(0.02)
                continue
            if why != "DoesNotExist":
                hints = {
                    "IncompatibleTypes": "it exists with another payload type (not a regimewatch "
                                         "stream, or another format)",
                    "IncompatibleOverflowBehavior": "it exists with overflow enabled (not a "
                                                    "regimewatch stream)",
                }
                raise Failure(f"cannot open stream service '{service}': {hints.get(why, why)}")
        spec = iox2.AttributeSpecifier.new()
        for k, v in ours.items():
            spec = spec.define(iox2.AttributeKey.new(k), iox2.AttributeValue.new(v))
        try:
            return stream_builder(iox2, node, name).create_with_attributes(spec)
        except iox2.PublishSubscribeCreateError as e:
            if str(e) in ("AlreadyExists", "IsBeingCreatedByAnotherInstance"):
                time.sleep(0.005)
                continue
            raise Failure(f"cannot create stream service '{service}': {e}")
    raise Failure(f"cannot open or create stream service '{service}': it keeps changing")


def events_subscriber(iox2, node, service):
    """events.rs: NAME/events, `[u8]` JSON records, safe overflow, history 64."""
    try:
        ev = (
            node.service_builder(iox2.ServiceName.new(service + "/events"))
            .publish_subscribe(iox2.Slice[ctypes.c_uint8])
            .enable_safe_overflow(True)
            .subscriber_max_buffer_size(EVENT_BUFFER)
            .history_size(EVENT_HISTORY)
            .open_or_create()
        )
        return ev, ev.subscriber_builder().history_request(EVENT_HISTORY).create()
    except (iox2.PublishSubscribeOpenOrCreateError, iox2.SubscriberCreateError) as e:
        raise Failure(f"cannot open the events service '{service}/events': {e}")


def position_subscriber(iox2, node, service):
    """position.rs: NAME/position, one `Position`, safe overflow, history 1."""
    try:
        pos = (
            node.service_builder(iox2.ServiceName.new(service + "/position"))
            .publish_subscribe(Position)
            .enable_safe_overflow(True)
            .subscriber_max_buffer_size(4)
            .history_size(1)
            .max_publishers(4)
            .max_subscribers(8)
            .open_or_create()
        )
        return pos, pos.subscriber_builder().history_request(1).create()
    except (iox2.PublishSubscribeOpenOrCreateError, iox2.SubscriberCreateError) as e:
        raise Failure(f"cannot open the position service '{service}/position': {e}")


class Positions:
    """The newest position of this stream's consumer seen so far."""

    def __init__(self, sub, sid):
        self.sub, self.sid, self.latest = sub, sid, None

    def read(self):
        while True:
            sample = self.sub.receive()
            if sample is None:
                return self.latest
            p = sample.payload().contents
            if p.stream_id == self.sid:
                self.latest = (p.instance, p.next_seq)


def receive_event(sub):
    sample = sub.receive()
    if sample is None:
        return None
    data = bytes(sample.payload().as_memory_view())
    try:
        return json.loads(data)
    except ValueError:
        raise Failure("an event on the events service is not JSON")


# ------------------------------------------------------------------------------------------
# The feed (src/transport/feeder.rs)


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--service", required=True, help="the stream (iceoryx2 service name)")
    p.add_argument("--data", required=True,
                   help="a folder from `regimewatch export`, or a CSV file to export first")
    p.add_argument("--per-episode", action="store_true",
                   help="one sample per episode instead of one per step")
    p.add_argument("--rate", type=float,
                   help="samples per second (steps, or episodes with --per-episode)")
    p.add_argument("--from-seq", type=int, default=0, help="first sequence number to publish")
    p.add_argument("--subscribers", type=int, default=1,
                   help="wait for this many subscribers before publishing (0: publish at once)")
    p.add_argument("--wait-timeout", type=float, default=60.0, help="seconds to wait for them")
    p.add_argument("--ack-timeout", type=float, default=5.0,
                   help="seconds to wait for a monitor to acknowledge the end of stream")
    p.add_argument("--on-loss", choices=("wait", "stop"), default="wait",
                   help="when the monitor disappears: wait for it to come back and resume where "
                        "it stands (default), or stop")
    p.add_argument("--reconnect-timeout", type=float,
                   help="with --on-loss wait: give up after this many seconds (default: never)")
    p.add_argument("--regimewatch", help="the regimewatch binary (to export a CSV file)")
    a = p.parse_args(argv)
    if a.rate is not None and not (a.rate > 0 and a.rate != float("inf")):
        p.error(f"--rate {a.rate}: expected a positive number of samples per second")
    if a.from_seq < 0 or a.subscribers < 0:
        p.error("--from-seq and --subscribers must be non-negative")
    if not (a.wait_timeout >= 0 and a.ack_timeout >= 0):
        p.error("--wait-timeout and --ack-timeout must be non-negative seconds")
    if a.reconnect_timeout is not None and not a.reconnect_timeout >= 0:
        p.error("--reconnect-timeout must be non-negative seconds")
    return a


def feed(a):
    try:
        import numpy  # noqa: F401
        import iceoryx2 as iox2
    except ImportError as e:
        raise Failure(f"{e}: install the bindings with `pip install iceoryx2==0.10.0 numpy`")
    try:
        from importlib.metadata import version

        found = version("iceoryx2")
    except Exception:  # noqa: BLE001 - a build without metadata: nothing to compare
        found = None
    if found is not None and not found.startswith("0.10."):
        print(f"warning: iceoryx2 {found} is installed; regimewatch speaks iceoryx2 0.10 "
              f"(pip install iceoryx2==0.10.0): the service may be refused", file=sys.stderr)
    if not os.path.exists(a.data):
        raise Failure(f"{a.data}: no such file or folder")
    with tempfile.TemporaryDirectory(prefix="regimewatch-feed-") as tmp:
        folder = export_csv(a.data, a.regimewatch, tmp) if os.path.isfile(a.data) else a.data
        meta, rows, ranges = load(folder)
    total = rows.shape[0]
    if a.from_seq > total:
        raise Failure(f"the first seq {a.from_seq} is past the end of the data "
                      f"({total} steps, seq 0..{total})")
    labels = [encode_label(str(l)) for l in meta["labels"]]
    width = rows.shape[1]
    notes = []

    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    try:
        iox2.ServiceName.new(a.service)
    except Exception as e:  # noqa: BLE001
        raise Failure(f"--service {a.service!r}: not a name iceoryx2 accepts ({e})")
    config = iox2_config(iox2)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("regimewatch-feed-py"))
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    node.try_cleanup_dead_nodes()  # shared memory left by processes that were killed
    service = create_or_open(iox2, node, a.service, meta, a.data)
    max_steps = max(e - s for s, e in ranges) if a.per_episode else 1
    publisher = (
        service.publisher_builder()
        .initial_max_slice_len(max(max_steps * width, 1))
        .allocation_strategy(iox2.AllocationStrategy.Static)
        .max_loaned_samples(2)
        .backpressure_strategy(iox2.BackpressureStrategy.RetryUntilDelivered)
        .create()
    )
    sid = stream_id(a.service)
    stats = {"samples": 0, "steps": 0, "dropped": 0}
    resumes = 0
    start = time.monotonic()

    def outcome(end, next_seq, acknowledged=None):
        elapsed = time.monotonic() - start
        return {
            "service": a.service, "end": end, "stats": dict(stats), "next_seq": next_seq,
            "total_steps": total, "elapsed_s": elapsed,
            "rate_per_s": stats["samples"] / elapsed if elapsed > 0 else 0.0,
            "acknowledged": acknowledged, "notes": notes, "resumes": resumes,
        }

    def subscribers():
        return service.dynamic_config.number_of_subscribers

    # wait for the monitor(s), then watch their number: losing one stops the feed
    deadline = time.monotonic() + a.wait_timeout
    while subscribers() < a.subscribers:
        if time.monotonic() > deadline:
            raise Failure(
                f"no subscriber on '{a.service}' after {a.wait_timeout:.1f} s (expected "
                f"{a.subscribers}): start the monitor first, or wait for 0 subscribers"
            )
        time.sleep(0.005)
    watched = subscribers() if a.subscribers > 0 else 0
    events = None
    if a.subscribers > 0:
        time.sleep(0.02)  # a subscriber connects to a new publisher when it next polls
        ev_service, events = events_subscriber(iox2, node, a.service)
        wait = time.monotonic()
        while (ev_service.dynamic_config.number_of_publishers == 0
               and time.monotonic() - wait < min(a.ack_timeout, 2.0)):
            time.sleep(0.001)
        while receive_event(events) is not None:  # earlier runs' history
            pass
    positions = None
    # The run of the consumer being fed (its `instance`), learnt as the feed starts: a monitor
    # publishes its position as it subscribes, then every 0.1 s. A position of another run means
    # the consumer was replaced, which the subscriber count alone misses when a monitor is
    # restarted between two samples (a slow feed, a sample a day).
    feeding = None
    if a.subscribers > 0 and a.on_loss == "wait":
        _pos_service, sub = position_subscriber(iox2, node, a.service)
        positions = Positions(sub, sid)
        wait = time.monotonic()
        while positions.read() is None and time.monotonic() - wait < 0.2:
            time.sleep(0.002)
        feeding = (positions.read() or (None, None))[0]
    last_position_check = time.monotonic()

    def consumer_replaced():
        """Whether a position of a run other than the one fed has arrived (checked every 0.1 s)."""
        nonlocal feeding, last_position_check
        if positions is None or time.monotonic() - last_position_check < 0.1:
            return False
        last_position_check = time.monotonic()
        p = positions.read()
        if p is None:
            return False
        if feeding is None:
            feeding = p[0]
        return p[0] != feeding

    def wait_for_consumer():
        """After a loss: (run, seq) of a consumer of a run other than the one fed, or None
        (timed out)."""
        lost = feeding if feeding is not None else (positions.read() or (None, None))[0]
        limit = a.reconnect_timeout
        began = last_cleanup = time.monotonic()
        while limit is None or time.monotonic() - began < limit:
            p = positions.read()
            if p is not None and p[0] != lost and subscribers() >= a.subscribers:
                time.sleep(0.02)  # let the new subscriber connect to this publisher
                q = positions.read()
                return q if q[0] == p[0] else p
            if time.monotonic() - last_cleanup > 0.5:
                node.try_cleanup_dead_nodes()  # the dead consumer's port, if nobody did
                last_cleanup = time.monotonic()
            time.sleep(0.002)
        return None

    # the first seq not published yet (an interrupted feed reports it, as feeder.rs does)
    next_seq = a.from_seq

    def send(header_fields, lo, hi):
        nonlocal next_seq
        n = hi - lo
        sample = publisher.loan_slice_uninit(n * width)
        h = sample.user_header().contents
        h.stream_id = sid
        for k, v in header_fields.items():
            setattr(h, k, v)
        h.width = width
        if n:
            ctypes.memmove(sample.payload_ptr, rows[lo:hi].ctypes.data, n * width * 8)
        sample = sample.assume_init()
        sample.user_header().contents.source_ts_ns = time.time_ns()
        reached = sample.send()
        next_seq = header_fields["seq"] + n
        stats["samples"] += 1
        stats["steps"] += n
        count = subscribers()
        stats["dropped"] += max(count - reached, 0)
        return count

    interval = 1.0 / a.rate if a.rate else None
    sent = 0

    def publish_from(from_seq):
        """Publishes from `from_seq` to the end of stream; None, or the seq after a loss."""
        nonlocal sent
        for e, (s, t) in enumerate(ranges):
            if t <= from_seq:
                continue
            first_t = max(from_seq - s, 0)
            if first_t > 0 and from_seq == a.from_seq:
                notes.append(
                    f"seq {from_seq} is step {first_t} of episode {e} (which starts at seq "
                    f"{s}): consumers drop that partial episode; starting from seq {s} would "
                    f"resend it whole"
                )
            chunks = [(s + first_t, t)] if a.per_episode else [
                (k, k + 1) for k in range(s + first_t, t)]
            for lo, hi in chunks:
                if interval is not None:
                    target = start + sent * interval
                    while (left := target - time.monotonic()) > 0:
                        time.sleep(left if left > 2e-4 else 0)
                sent += 1
                count = send({
                    "seq": lo, "episode": e, "step": lo - s, "n_steps": hi - lo,
                    "flags": END_OF_EPISODE if hi == t else 0, "label": labels[e],
                }, lo, hi)
                if (watched and count < watched) or consumer_replaced():
                    return hi
        if send({"seq": total, "flags": END_OF_STREAM}, 0, 0) < watched:
            return total
        return None

    from_seq = a.from_seq
    try:
        while (lost_at := publish_from(from_seq)) is not None:
            if positions is None:
                return outcome("subscriber_lost", lost_at), 1
            found = wait_for_consumer()
            if found is None:
                notes.append(f"no consumer came back within {a.reconnect_timeout:.1f} s")
                return outcome("subscriber_lost", lost_at), 1
            feeding, seq = found
            if seq > total:
                raise Failure(f"the consumer of '{a.service}' asks for seq {seq}, past the end "
                              f"of the data ({total} steps): it was fed other data")
            notes.append(f"the consumer was lost after seq {max(lost_at - 1, 0)}; a new one "
                         f"stands at seq {seq}: resumed there")
            resumes += 1
            from_seq = next_seq = seq
            watched = subscribers()
            while receive_event(events) is not None:  # positions is set only with events
                pass
    except KeyboardInterrupt:
        return outcome("interrupted", next_seq), 130
    if stats["dropped"] > 0:
        notes.append(
            f"{stats['dropped']} deliveries did not reach a subscriber that was registered but "
            f"not connected (or gone): consumers report the gap"
        )
    acked = None
    if events is not None:
        acked = False
        deadline = time.monotonic() + a.ack_timeout
        while time.monotonic() < deadline:
            v = receive_event(events)
            if v is None:
                time.sleep(0.001)
            elif v.get("event") == "stream_end" and v.get("next_seq") == total:
                acked = True
                break
        if not acked:
            notes.append(
                f"no monitor acknowledged the end of the stream within {a.ack_timeout:.1f} s: "
                f"a consumer that had not connected yet may have missed samples"
            )
    return outcome("finished", total, acked), 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    a = parse_args(sys.argv[1:] if argv is None else argv)
    # Ctrl-C and SIGTERM stop the feed between samples, as they stop `regimewatch feed` (set
    # explicitly: a shell starts background jobs with SIGINT ignored)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        result, status = feed(a)
    except Failure as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(result))
    if result["end"] == "subscriber_lost":
        print(
            f"error: a subscriber of '{a.service}' disappeared after seq "
            f"{max(result['next_seq'] - 1, 0)}: stopped so that nothing goes unseen; restart the "
            f"monitor, then --from-seq the seq it prints",
            file=sys.stderr,
        )
    return status


if __name__ == "__main__":
    sys.exit(main())
