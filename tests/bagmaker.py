"""Write small ROS 1 and ROS 2 bags with the rosbags package, for the reader's tests."""

import numpy as np


def write_bag(path, t, position, force, *, ros1, position_type="PointStamped", marker=False,
              position_every=1):
    """``marker``: the position also on a third topic, ``/probe/marker``; ``position_every``: the
    position written at every that many force messages (a slower stream)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = store.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]
    Vector3 = T["geometry_msgs/msg/Vector3"]
    Point = T["geometry_msgs/msg/Point"]
    wrench_type = "geometry_msgs/msg/WrenchStamped"
    pos_type = f"geometry_msgs/msg/{position_type}"

    def header(stamp, seq):
        sec = int(np.floor(stamp))
        ns = int(round((stamp - sec) * 1e9))
        kw = {"seq": seq} if ros1 else {}
        return Header(**kw, stamp=Time(sec=sec, nanosec=ns), frame_id="probe")

    def position_msg(stamp, x, seq):
        if position_type == "PointStamped":
            return T[pos_type](header=header(stamp, seq), point=Point(x=0.0, y=0.0, z=x))
        unit = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        pose = T["geometry_msgs/msg/Pose"](position=Point(x=0.0, y=0.0, z=x), orientation=unit)
        return T[pos_type](header=header(stamp, seq), pose=pose)

    if ros1:
        from rosbags.rosbag1 import Writer

        serialize = store.serialize_ros1
        writer = Writer(path)
    else:
        from rosbags.rosbag2 import Writer

        serialize = store.serialize_cdr
        writer = Writer(path, version=8)
    with writer:
        cf = writer.add_connection("/probe/wrench", wrench_type, typestore=store)
        cp = writer.add_connection("/probe/position", pos_type, typestore=store)
        cm = writer.add_connection("/probe/marker", pos_type, typestore=store) if marker else None
        zero = Vector3(x=0.0, y=0.0, z=0.0)
        for i, (stamp, x, f) in enumerate(zip(t, position, force, strict=True)):
            ns = int(round(stamp * 1e9)) + 1_000_000_000
            w = T[wrench_type](header=header(stamp + 1.0, i),
                               wrench=T["geometry_msgs/msg/Wrench"](force=Vector3(x=0.0, y=0.0, z=f),
                                                                    torque=zero))
            if i % position_every == 0:
                writer.write(cp, ns, serialize(position_msg(stamp + 1.0, x, i), pos_type))
            if cm is not None:
                writer.write(cm, ns, serialize(position_msg(stamp + 1.0, x, i), pos_type))
            writer.write(cf, ns, serialize(w, wrench_type))
