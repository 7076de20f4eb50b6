"""Reading the project's bags with an independent reader: the rosbags library (pure Python,
from PyPI; it shares no code with the recorder or with mcap-ros2-support)."""
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def rosbags_read(bag_dir):
    """Every message of the bag decoded by rosbags (an independent reader): {topic: [msg]}."""
    store = get_typestore(Stores.ROS2_JAZZY)
    out = {}
    with Reader(bag_dir) as reader:
        # the bag carries our own types' definitions: register them from the file's schemas
        for conn in reader.connections:
            if conn.msgdef.data:
                types = {}
                for i, part in enumerate(conn.msgdef.data.split("=" * 80)):
                    part = part.strip("\n")
                    if i == 0:
                        types.update(get_types_from_msg(part, conn.msgtype))
                    else:
                        name, _, text = part.partition("\n")
                        types.update(get_types_from_msg(text, name.removeprefix("MSG: ").strip()))
                store.register(types)
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(store.deserialize_cdr(raw, conn.msgtype))
        meta = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    return out, meta
