"""The independent ROS 2 peer of hapticd's ROS 2 tests (tests/ros2.rs): a zenoh router
in-process (eclipse-zenoh), and rmw_zenoh clients made with zenoh-ros2-sdk, a pure-Python
rmw_zenoh implementation, with rosbags' CDR serialiser.

Every message definition comes from tests/ros2/msgs/<pkg>/msg/<Name>.msg (the SDK would
fetch them with git at run time; the tests ship them).

    peer.py router PORT            run a router on tcp/127.0.0.1:PORT until stdin closes
    peer.py hashes                 print each type's RIHS01 hash (see hashes.py)
    peer.py cdr                    read {type: hex} from stdin (hapticd's encodings of the
                                   fixed messages below), check each decodes to them, and
                                   print {type: hex} of rosbags' own encodings
    peer.py range PORT N           subscribe to /sonar_1../sonar_12 and print the first N
                                   Range messages, one JSON object a line
    peer.py twist PORT VX WZ [TYPE TOPIC]
                                   publish a twist of (VX, WZ) at 20 Hz until stdin closes, as
                                   TYPE (twist: geometry_msgs/Twist, the default; twist_stamped:
                                   geometry_msgs/TwistStamped; odometry: the twist of
                                   nav_msgs/Odometry) on TOPIC (default /cmd_vel)
    peer.py command PORT TOPIC     subscribe to Twist on TOPIC and print each as it comes, as
                                   {"vx", "vy", "wz", "t"} (t: the peer's monotonic s), until
                                   1 s after a zero twist that follows a moving one
    peer.py graph PORT [DOMAIN]    print the ROS graph of DOMAIN (default 0) as JSON: nodes
                                   and topic endpoints
    peer.py tf_static PORT         subscribe late to /tf_static as rmw_zenoh does (a zenoh-ext
                                   AdvancedSubscriber with history) and print the transforms
                                   and the raw attachment, then the publishers (below)
    peer.py attachments PORT DOMAIN
                                   a plain zenoh subscriber to every data key of DOMAIN: print
                                   each sample's key and raw attachment as it comes, until
                                   stdin closes; then the publishers (below)
    peer.py outputs PORT SECONDS   subscribe to /hapticd/force (WrenchStamped), /hapticd/obstacles
                                   (PointCloud2) and /hapticd/map (OccupancyGrid); from 0.5 s after
                                   the first force, count the forces for SECONDS and print them
                                   with the last cloud and map seen
The publishers are one line {"publishers": [...]}: every publisher's liveliness token
in the graph, with its node, topic, the data key its samples go to, and its GID as
rmw_zenoh derives it, computed here with the xxhash package (the C xxHash): the
XXH3-128 of the token's key expression, the low 64 bits then the high 64, each
little-endian (rmw_zenoh's liveliness_utils.cpp copies `low64` then `high64` in the
machine's order).
Each prints "ready" on its own line once it is connected and declared.
"""

import json
import math
import sys
import threading
import time
from pathlib import Path

MSGS = Path(__file__).resolve().parent / "msgs"


def say(obj):
    print(obj if isinstance(obj, str) else json.dumps(obj), flush=True)


def wait_stdin():
    for _ in sys.stdin:
        pass


def zenoh_config(mode, port):
    """A session of MODE ("router" listening, "client" connecting) on the loopback's
    PORT, with no scouting. Everything here goes over TCP on the loopback, so the
    shared-memory transport is off: eclipse-zenoh would make a segment in /dev/shm that
    a peer the test stops leaves behind."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    where = "listen" if mode == "router" else "connect"
    conf.insert_json5(f"{where}/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/shared_memory/enabled", "false")
    return conf


def router(port):
    import zenoh

    session = zenoh.open(zenoh_config("router", port))
    say("ready")
    wait_stdin()
    session.close()


def registry():
    # The global registry must be made on our folder before the SDK makes its own.
    from zenoh_ros2_sdk.message_registry import get_registry

    return get_registry(str(MSGS))


def store():
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    s = get_typestore(Stores.EMPTY)
    for path in sorted(MSGS.glob("*/msg/*.msg")):
        s.register(get_types_from_msg(path.read_text(), f"{path.parent.parent.name}/msg/{path.stem}"))
    return s


def fixed(s):
    """One message of each type, the same values as tests/ros2.rs's."""
    t = s.types
    Time = t["builtin_interfaces/msg/Time"]
    Header = t["std_msgs/msg/Header"]
    V3 = t["geometry_msgs/msg/Vector3"]
    Q = t["geometry_msgs/msg/Quaternion"]
    P = t["geometry_msgs/msg/Point"]
    Pose = t["geometry_msgs/msg/Pose"]
    Twist = t["geometry_msgs/msg/Twist"]
    h = Header(stamp=Time(sec=1700000000, nanosec=123456789), frame_id="sonar_7")
    twist = Twist(linear=V3(x=0.5, y=-0.25, z=0.0), angular=V3(x=0.0, y=0.0, z=1.5))
    np = __import__("numpy")
    cov = np.arange(36, dtype=np.float64)
    return {
        "geometry_msgs/msg/Twist": twist,
        "geometry_msgs/msg/TwistStamped": t["geometry_msgs/msg/TwistStamped"](header=h, twist=twist),
        "nav_msgs/msg/Odometry": t["nav_msgs/msg/Odometry"](
            header=h,
            child_frame_id="base_link",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=Pose(position=P(x=1.0, y=2.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.6, w=0.8)),
                covariance=cov,
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov * 2),
        ),
        "sensor_msgs/msg/Range": t["sensor_msgs/msg/Range"](
            header=h, radiation_type=0, field_of_view=1.0471976, min_range=0.1524,
            max_range=6.4516, range=1.25, variance=0.0,
        ),
        "geometry_msgs/msg/WrenchStamped": t["geometry_msgs/msg/WrenchStamped"](
            header=h, wrench=t["geometry_msgs/msg/Wrench"](force=V3(x=-3.0, y=0.5, z=0.0), torque=V3(x=0.0, y=0.0, z=0.0)),
        ),
        "sensor_msgs/msg/PointCloud2": t["sensor_msgs/msg/PointCloud2"](
            header=h, height=1, width=2,
            fields=[
                t["sensor_msgs/msg/PointField"](name="x", offset=0, datatype=7, count=1),
                t["sensor_msgs/msg/PointField"](name="y", offset=4, datatype=7, count=1),
            ],
            is_bigendian=False, point_step=8, row_step=16,
            data=np.arange(16, dtype=np.uint8), is_dense=True,
        ),
        "nav_msgs/msg/OccupancyGrid": t["nav_msgs/msg/OccupancyGrid"](
            header=h,
            info=t["nav_msgs/msg/MapMetaData"](
                map_load_time=Time(sec=3, nanosec=4), resolution=0.05, width=3, height=2,
                origin=Pose(position=P(x=-1.5, y=-2.5, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0)),
            ),
            data=np.array([-1, 0, 100, 65, -1, 7], dtype=np.int8),
        ),
        "tf2_msgs/msg/TFMessage": t["tf2_msgs/msg/TFMessage"](transforms=[
            t["geometry_msgs/msg/TransformStamped"](
                header=Header(stamp=Time(sec=5, nanosec=6), frame_id="base_link"),
                child_frame_id=f"sonar_{i}",
                transform=t["geometry_msgs/msg/Transform"](
                    translation=V3(x=0.29, y=-0.13 * i, z=0.0), rotation=Q(x=0.0, y=0.0, z=0.2588190451, w=0.9659258263),
                ),
            )
            for i in (1, 2)
        ]),
    }


def same(a, b, path="msg"):
    """Field-by-field equality of two rosbags messages (arrays and floats included)."""
    import numpy as np

    if hasattr(a, "__dataclass_fields__"):
        for f in a.__dataclass_fields__:
            if f.startswith("__"):
                continue
            same(getattr(a, f), getattr(b, f), f"{path}.{f}")
    elif isinstance(a, np.ndarray):
        if not np.array_equal(a, np.asarray(b)):
            raise AssertionError(f"{path}: {a!r} != {b!r}")
    elif isinstance(a, list):
        if len(a) != len(b):
            raise AssertionError(f"{path}: {len(a)} != {len(b)} elements")
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        if not (a == b or (math.isnan(a) and math.isnan(b)) or abs(a - b) <= 1e-6 * max(1.0, abs(a))):
            raise AssertionError(f"{path}: {a!r} != {b!r}")
    elif a != b:
        raise AssertionError(f"{path}: {a!r} != {b!r}")


def cdr():
    s = store()
    msgs = fixed(s)
    theirs = json.loads(sys.stdin.read())
    failures = []
    for name, msg in msgs.items():
        try:
            got = s.deserialize_cdr(bytes.fromhex(theirs[name]), name)
            same(msg, got)
        except Exception as e:  # noqa: BLE001 - every type is reported
            failures.append(f"{name}: {type(e).__name__}: {e}")
    say({name: bytes(s.serialize_cdr(msg, name)).hex() for name, msg in msgs.items()})
    if failures:
        print("\n".join(failures), file=sys.stderr)
        sys.exit(1)


def range_(port, n):
    registry()
    from zenoh_ros2_sdk import ROS2Subscriber

    got = []
    done = threading.Event()
    lock = threading.Lock()

    # Every topic's subscription is declared on its own, so the first ones may deliver
    # many messages before the last is matched: take at least n, and go on until each
    # topic has delivered one (at most 20 n in all, so a topic that never comes fails
    # with a readable list).
    seen = set()

    def on(topic):
        def f(m):
            with lock:
                if not done.is_set() and len(got) < 20 * n:
                    seen.add(topic)
                    got.append({
                        "topic": topic, "frame_id": m.header.frame_id, "stamp": m.header.stamp.sec,
                        "radiation_type": m.radiation_type, "field_of_view": m.field_of_view,
                        "min_range": m.min_range, "max_range": m.max_range,
                        "range": None if math.isnan(m.range) else (
                            "inf" if m.range == math.inf else "-inf" if m.range == -math.inf else m.range),
                        "variance": m.variance,
                    })
                if len(got) >= n and len(seen) == 12:
                    done.set()
        return f

    subs = [
        ROS2Subscriber(topic=f"/sonar_{i}", msg_type="sensor_msgs/msg/Range", callback=on(f"/sonar_{i}"),
                       router_port=port, node_name=f"range_test_{i}")
        for i in range(1, 13)
    ]
    say("ready")
    done.wait(60)
    with lock:
        for g in got:
            say(g)
    for s in subs:
        s.close()


TWIST_TYPES = {
    "twist": "geometry_msgs/msg/Twist",
    "twist_stamped": "geometry_msgs/msg/TwistStamped",
    "odometry": "nav_msgs/msg/Odometry",
}


def twist(port, vx, wz, kind="twist", topic="/cmd_vel"):
    registry()
    from zenoh_ros2_sdk import ROS2Publisher

    pub = ROS2Publisher(topic=topic, msg_type=TWIST_TYPES[kind], router_port=port,
                        node_name="twist_test")
    stop = threading.Event()
    threading.Thread(target=lambda: (wait_stdin(), stop.set()), daemon=True).start()
    say("ready")
    t = pub.session_mgr.store.types
    V3 = t["geometry_msgs/msg/Vector3"]

    def fields():
        tw = t["geometry_msgs/msg/Twist"](linear=V3(x=vx, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=wz))
        if kind == "twist":
            return {"linear": tw.linear, "angular": tw.angular}
        now = time.time_ns()
        Time = t["builtin_interfaces/msg/Time"]
        header = t["std_msgs/msg/Header"](
            stamp=Time(sec=now // 10**9, nanosec=now % 10**9),
            frame_id="odom" if kind == "odometry" else "base_link")
        if kind == "twist_stamped":
            return {"header": header, "twist": tw}
        np = __import__("numpy")
        return {
            "header": header, "child_frame_id": "base_link",
            "pose": t["geometry_msgs/msg/PoseWithCovariance"](
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                    orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
                covariance=np.zeros(36, dtype=np.float64)),
            "twist": t["geometry_msgs/msg/TwistWithCovariance"](
                twist=tw, covariance=np.zeros(36, dtype=np.float64)),
        }

    while not stop.wait(0.05):
        pub.publish(**fields())
    pub.close()


def command(port, topic):
    registry()
    from zenoh_ros2_sdk import ROS2Subscriber

    got = []
    zero_after_moving = threading.Event()
    lock = threading.Lock()

    def on(m):
        with lock:
            got.append({"vx": m.linear.x, "vy": m.linear.y, "wz": m.angular.z, "t": time.monotonic()})
            say(got[-1])
            moving = any(g["vx"] != 0.0 for g in got)
            if moving and m.linear.x == 0.0 and m.linear.y == 0.0 and m.angular.z == 0.0:
                zero_after_moving.set()

    sub = ROS2Subscriber(topic=topic, msg_type="geometry_msgs/msg/Twist", callback=on,
                         router_port=port, node_name="command_test")
    say("ready")
    zero_after_moving.wait(60)
    # Whatever comes after the zero twist: the daemon must stay silent once stale.
    time.sleep(1.0)
    sub.close()


def graph(port, domain=0):
    registry()
    from zenoh_ros2_sdk.discovery import get_topic_info, get_topic_names_and_types
    from zenoh_ros2_sdk.session import ZenohSession

    session = ZenohSession.get_instance("127.0.0.1", port)
    say("ready")
    nodes = []
    for reply in session.liveliness.get(f"@ros2_lv/{domain}/*/*/*/NN/**", timeout=2.0):
        if reply.ok is not None:
            parts = str(reply.ok.key_expr).split("/")
            nodes.append({"domain": parts[1], "zid": parts[2], "namespace": parts[7], "name": parts[8]})
    topics = get_topic_names_and_types(domain_id=domain, router_port=port, timeout=2.0)
    infos = {}
    for name, _types in topics:
        info = get_topic_info(name, domain_id=domain, router_port=port, timeout=2.0, verbose=True)
        if info is None:
            continue
        infos[name] = {
            "types": info.topic_types,
            "publishers": [{"node": e.node_name, "namespace": e.node_namespace, "type": e.topic_type,
                            "hash": e.type_hash, "qos": e.qos} for e in info.publishers],
            "subscribers": [{"node": e.node_name, "namespace": e.node_namespace, "type": e.topic_type,
                             "hash": e.type_hash, "qos": e.qos} for e in info.subscribers],
        }
    say({"nodes": nodes, "topics": infos})


def client(port):
    """A plain zenoh client session of the router on PORT."""
    import zenoh

    return zenoh.open(zenoh_config("client", port))


def raw_attachment(sample):
    att = sample.attachment
    return bytes(att.to_bytes()).hex() if att is not None else None


def publishers(session, domain):
    """Every publisher's token in DOMAIN's graph, with the GID rmw_zenoh derives from it."""
    import xxhash

    out = []
    for reply in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=2.0):
        if reply.ok is None:
            continue
        key = str(reply.ok.key_expr)
        parts = key.split("/")
        # @ros2_lv/domain/zid/nid/id/MP/enclave/ns/node/topic/type/hash/qos
        if len(parts) < 13 or parts[5] != "MP":
            continue
        topic = parts[9].replace("%", "/")
        h = xxhash.xxh3_128_intdigest(key.encode())
        out.append({
            "token": key, "node": parts[8], "namespace": parts[7].replace("%", "/"), "topic": topic,
            "data_key": f"{parts[1]}/{topic.strip('/')}/{parts[10]}/{parts[11]}",
            "gid": h.to_bytes(16, "little").hex(),
        })
    return out


def attachments(port, domain):
    session = client(port)
    lock = threading.Lock()
    # A callback already under way when the subscriber is undeclared may still run
    # after it: once the publishers are said, it says nothing, so they stay last.
    done = [False]

    def on(sample):
        with lock:
            if done[0]:
                return
            say({"key": str(sample.key_expr), "attachment": raw_attachment(sample),
                 "received_ns": time.time_ns()})

    sub = session.declare_subscriber(f"{domain}/**", on)
    say("ready")
    wait_stdin()
    sub.undeclare()
    with lock:
        done[0] = True
        say({"publishers": publishers(session, domain)})
    session.close()


def outputs(port, seconds):
    registry()
    from zenoh_ros2_sdk import ROS2Subscriber

    lock = threading.Lock()
    forces = []
    last = {}
    first_force = threading.Event()
    counting = {"until": None}

    def on_force(m):
        now = time.monotonic()
        with lock:
            if counting["until"] is None:
                # From half a second after the first: what queued while the SDK got
                # going arrives in a burst, and is not the rate.
                counting["from"] = now + 0.5
                counting["until"] = counting["from"] + seconds
                first_force.set()
            if counting["from"] <= now < counting["until"]:
                f = m.wrench.force
                forces.append({"frame_id": m.header.frame_id, "x": f.x, "y": f.y, "z": f.z,
                               "torque": [m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]})

    def on_cloud(m):
        with lock:
            last["cloud"] = {
                "frame_id": m.header.frame_id, "height": m.height, "width": m.width,
                "fields": [{"name": f.name, "offset": f.offset, "datatype": f.datatype, "count": f.count}
                           for f in m.fields],
                "point_step": m.point_step, "row_step": m.row_step, "data_len": len(m.data),
                "is_bigendian": bool(m.is_bigendian), "is_dense": bool(m.is_dense),
            }

    def on_map(m):
        with lock:
            i = m.info
            last["map"] = {
                "frame_id": m.header.frame_id, "width": i.width, "height": i.height,
                "resolution": i.resolution, "origin": [i.origin.position.x, i.origin.position.y],
                "data_len": len(m.data), "known": int(sum(1 for c in m.data if c != -1)),
            }

    subs = [
        ROS2Subscriber(topic="/hapticd/force", msg_type="geometry_msgs/msg/WrenchStamped",
                       callback=on_force, router_port=port, node_name="force_test"),
        ROS2Subscriber(topic="/hapticd/obstacles", msg_type="sensor_msgs/msg/PointCloud2",
                       callback=on_cloud, router_port=port, node_name="cloud_test"),
        ROS2Subscriber(topic="/hapticd/map", msg_type="nav_msgs/msg/OccupancyGrid",
                       callback=on_map, router_port=port, node_name="map_test"),
    ]
    say("ready")
    first_force.wait(60)
    time.sleep(seconds + 1.0)
    # The first cloud and map may come after the first force: wait for them too.
    for _ in range(100):
        with lock:
            if "cloud" in last and "map" in last:
                break
        time.sleep(0.1)
    with lock:
        say({"forces": forces, "seconds": seconds, **last})
    for sub in subs:
        sub.close()


def tf_static(port):
    import zenoh.ext

    s = store()
    session = client(port)
    from zenoh_ros2_sdk.utils import ros2_to_dds_type

    import hashes

    name = "tf2_msgs/msg/TFMessage"
    key = f"0/tf_static/{ros2_to_dds_type(name)}/{hashes.sdk_hashes()[name]}"
    got = []
    done = threading.Event()

    def on(sample):
        msg = s.deserialize_cdr(bytes(sample.payload.to_bytes()), name)
        got.append({
            "key": str(sample.key_expr), "attachment": raw_attachment(sample),
            "received_ns": time.time_ns(),
            "transforms": [{
                "parent": t.header.frame_id, "child": t.child_frame_id,
                "x": t.transform.translation.x, "y": t.transform.translation.y,
                "qz": t.transform.rotation.z, "qw": t.transform.rotation.w,
            } for t in msg.transforms],
        })
        done.set()

    # As rmw_zenoh 1.x subscribes for transient local: history, late publishers detected.
    sub = zenoh.ext.declare_advanced_subscriber(
        session, key, on,
        history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=1),
    )
    say("ready")
    done.wait(20)
    for g in got:
        say(g)
    sub.undeclare()
    say({"publishers": publishers(session, 0)})
    session.close()


def main():
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "router":
        router(int(args[0]))
    elif cmd == "hashes":
        import hashes

        sys.argv = [sys.argv[0]]
        hashes.main()
    elif cmd == "cdr":
        cdr()
    elif cmd == "range":
        range_(int(args[0]), int(args[1]))
    elif cmd == "twist":
        twist(int(args[0]), float(args[1]), float(args[2]), *args[3:5])
    elif cmd == "command":
        command(int(args[0]), args[1])
    elif cmd == "graph":
        graph(int(args[0]), int(args[1]) if len(args) > 1 else 0)
    elif cmd == "attachments":
        attachments(int(args[0]), int(args[1]))
    elif cmd == "outputs":
        outputs(int(args[0]), float(args[1]))
    elif cmd == "tf_static":
        tf_static(int(args[0]))
    else:
        sys.exit(f"unknown command {cmd!r}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
