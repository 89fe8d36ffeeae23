"""The log's 3D scene: Foxglove records (checked with Foxglove's own generated classes and published schemas, not a
copy), the robot's poses from the ground truth, its geoms once, the measured and reference markers, and a bench
run's log that holds them and still reads."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import orjson
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader

from bench.log.foxglove_channels import (
    REFERENCE_TOPIC,
    ROBOT_TOPIC,
    TOPIC_MESSAGES,
    TRANSFORMS_TOPIC,
    TRUTH_TOPIC,
    schema_of,
)
from bench.log.foxglove_layout import layout
from bench.log.foxglove_scene import SCENE_PERIOD_NS, RobotScene, convex_hull
from bench.log.log_reader import BenchLogReader, LogReadError
from bench.log.mcap_log import BenchLog
from bench.runner import scenario
from bench.runner.run import MODEL_PATH, BenchRun, RunOptions
from tests.conftest import free_port_range

DECODER = {ROBOT_TOPIC: SceneUpdate, TRUTH_TOPIC: SceneUpdate, REFERENCE_TOPIC: SceneUpdate}
DECODER[TRANSFORMS_TOPIC] = FrameTransforms
RUN_S = 0.4


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MODEL_PATH))


def _posed(model: mujoco.MjModel) -> mujoco.MjData:
    """A pose far from the model's zero: the base moved and turned, every joint at some angle."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    data.qpos[:3] = [1.25, -0.5, 0.93]
    quat = rng.normal(size=4)
    data.qpos[3:7] = quat / np.linalg.norm(quat)
    data.qpos[7:] = rng.uniform(-0.4, 0.4, model.nq - 7)
    mujoco.mj_kinematics(model, data)
    return data


def _compose(transforms: FrameTransforms) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each frame's pose in ``world`` (position, rotation matrix) by chaining the decoded transforms."""
    poses = {"world": (np.zeros(3), np.eye(3))}
    pending = list(transforms.transforms)
    while pending:
        t = pending.pop(0)
        if t.parent_frame_id not in poses:
            pending.append(t)
            continue
        p, r = poses[t.parent_frame_id]
        q = np.array([t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z])
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, q)
        poses[t.child_frame_id] = (p + r @ [t.translation.x, t.translation.y, t.translation.z], r @ rot.reshape(3, 3))
    return poses


def test_the_transforms_chain_world_to_soles_and_give_every_body_its_ground_truth_pose(model):
    data = _posed(model)
    scene = RobotScene(model)
    decoded = FrameTransforms.FromString(scene.transforms(data.qpos.tolist(), 1_020_000_000).encode())
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(model.nbody)]
    assert [t.child_frame_id for t in decoded.transforms] == names[1:]
    first = decoded.transforms[0]
    assert (first.parent_frame_id, first.child_frame_id) == ("world", "pelvis")
    assert [first.translation.x, first.translation.y, first.translation.z] == data.qpos[:3].tolist()
    assert (first.timestamp.seconds, first.timestamp.nanos) == (1, 20_000_000)
    parents = {t.child_frame_id: t.parent_frame_id for t in decoded.transforms}
    chain, frame = [], "sole_l"
    while frame != "world":
        chain.append(frame)
        frame = parents[frame]
    assert chain[-1] == "pelvis" and chain[0] == "sole_l" and "shank_l" in chain
    for name, (position, rotation) in _compose(decoded).items():
        if name == "world":
            continue
        body = names.index(name)
        np.testing.assert_allclose(position, data.xpos[body], atol=1e-12)
        np.testing.assert_allclose(rotation, data.xmat[body].reshape(3, 3), atol=1e-12)


def test_the_robot_is_one_scene_update_with_every_body_s_geoms_in_its_frame(model):
    decoded = SceneUpdate.FromString(RobotScene(model).robot(0).encode())
    by_body = {e.id: e for e in decoded.entities}
    for body in range(1, model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        geoms = range(model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body])
        kinds = [int(model.geom_type[g]) for g in geoms]
        entity = by_body[name]
        assert entity.frame_id == name and entity.frame_locked
        assert len(entity.cubes) == kinds.count(mujoco.mjtGeom.mjGEOM_BOX)
        capsules = kinds.count(mujoco.mjtGeom.mjGEOM_CAPSULE)
        assert len(entity.cylinders) == kinds.count(mujoco.mjtGeom.mjGEOM_CYLINDER) + capsules
        assert len(entity.spheres) == kinds.count(mujoco.mjtGeom.mjGEOM_SPHERE) + 2 * capsules
    sole = by_body["sole_l"].cubes[0]
    assert [sole.size.x, sole.size.y, sole.size.z] == pytest.approx([0.24, 0.12, 0.02])  # l_x x l_y plate
    assert len(by_body) == model.nbody - 1  # the world's only geom is the floor plane: left to the grid


def test_truth_markers_sit_at_the_measured_zmp_com_and_around_the_soles_in_contact(model):
    data = _posed(model)
    scene = RobotScene(model)
    scene.transforms(data.qpos.tolist(), 0)
    record = {
        "com": [0.1, 0.02, 0.9],
        "zmp": [0.05, -0.01],
        "feet": {"l": {"in_contact": True}, "r": {"in_contact": False}},
    }
    entities = {e.id: e for e in SceneUpdate.FromString(scene.truth(record, 0).encode()).entities}
    zmp = entities["truth/zmp"].spheres[0].pose.position
    assert (zmp.x, zmp.y) == (0.05, -0.01)
    com = entities["truth/com"].spheres[0].pose.position
    assert (com.x, com.y, com.z) == (0.1, 0.02, 0.9)
    (loop,) = entities["truth/support"].lines
    sole = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "sole_l")
    centre = np.mean([[p.x, p.y] for p in loop.points], axis=0)
    np.testing.assert_allclose(centre, data.geom_xpos[sole][:2], atol=0.03)  # the left sole's hull only
    assert len(loop.points) == 4
    record["zmp"], record["feet"]["l"]["in_contact"] = [None, None], False  # in the air: no ZMP, no polygon
    entities = {e.id: e for e in SceneUpdate.FromString(scene.truth(record, 0).encode()).entities}
    assert not entities["truth/zmp"].spheres and not entities["truth/support"].lines  # replace the old ones


def test_reference_markers_and_the_support_polygon_follow_the_host_s_support_phase(model):
    scene = RobotScene(model)
    record = {
        "cog": [0.2, 0.03, 0.93],
        "zmp": [0.18, 0.05],
        "left_foot": [0.3, 0.086, 0.0],
        "right_foot": [0.0, -0.086, 0.0],
        "support": "DOUBLE",
    }
    entities = {e.id: e for e in SceneUpdate.FromString(scene.reference(record, 0).encode()).entities}
    cog = entities["reference/cog"].spheres[0].pose.position
    assert (cog.x, cog.y, cog.z) == (0.2, 0.03, 0.93)
    zmp = entities["reference/zmp"].spheres[0].pose.position
    assert (zmp.x, zmp.y) == (0.18, 0.05)
    (double,) = entities["reference/support"].lines
    xs, ys = [p.x for p in double.points], [p.y for p in double.points]
    assert (min(xs), max(xs)) == pytest.approx((-0.12, 0.42)) and (min(ys), max(ys)) == pytest.approx((-0.146, 0.146))
    assert len(double.points) == 6  # two offset rectangles: a hexagon
    record["support"] = "RIGHT"
    entities = {e.id: e for e in SceneUpdate.FromString(scene.reference(record, 0).encode()).entities}
    (single,) = entities["reference/support"].lines
    assert max(p.x for p in single.points) == pytest.approx(0.12) and len(single.points) == 4
    assert len(entities["reference/soles"].lines) == 2


def test_planned_footsteps_are_sole_outlines_at_their_yaw_replaced_at_each_plan(model):
    """A footstep at yaw 90° has its long side (l_x) along y; the plan is drawn whenever it is new."""
    scene = RobotScene(model)
    hx, hy, _ = scene._sole_half
    plan = {
        "footsteps": [
            {"side": "left", "position": [0.0, 0.1, 0.0], "yaw": 0.0},
            {"side": "right", "position": [0.5, -0.1, 0.05], "yaw": np.pi / 2},
        ]
    }
    (record,) = scene.records("/host/footsteps", 7, orjson.dumps(plan))
    assert record.topic == "/3d/reference"
    (entity,) = SceneUpdate.FromString(record.data).entities
    assert entity.id == "reference/footsteps" and len(entity.lines) == 2
    flat, turned = entity.lines

    def extent(line) -> tuple[float, float]:
        return max(p.x for p in line.points), max(p.y for p in line.points)

    assert extent(flat) == pytest.approx((hx, 0.1 + hy)) and extent(turned) == pytest.approx((0.5 + hy, -0.1 + hx))
    assert turned.points[0].z == pytest.approx(0.05, abs=0.01) and flat.color.b > flat.color.r  # left in blue


def test_the_host_logs_its_footstep_plan_once_and_again_after_a_re_plan():
    from host_controller.gait_parameters import GaitParameters
    from host_controller.reference_trajectory import ReferenceGenerator

    generator = ReferenceGenerator(GaitParameters())
    first = generator.plan_record_if_new()
    assert first is not None and len(first["footsteps"]) == len(generator.plan)
    assert generator.plan_record_if_new() is None
    generator.shift_remaining(generator.single_support_start(2), (0.0, 0.05))
    moved = generator.plan_record_if_new()
    assert moved is not None and moved != first and generator.plan_record_if_new() is None


def standing_truth(model: mujoco.MjModel) -> bytes:
    """A ``/ground_truth`` record of the model standing in its initial pose on both feet."""
    return orjson.dumps(
        {
            "qpos": mujoco.MjData(model).qpos.tolist(),
            "com": [0, 0, 0.9],
            "zmp": [0, 0],
            "feet": {"l": {"in_contact": True}, "r": {"in_contact": True}},
        }
    )


def test_records_come_at_50_hz_of_log_time_and_the_robot_once(model):
    scene = RobotScene(model)
    truth = standing_truth(model)
    topics = []
    for t in range(0, 100_000_000, 2_000_000):  # a ground truth every 2 ms for 100 ms
        topics += [(r.topic, r.log_time_ns) for r in scene.records("/ground_truth", t, truth)]
    assert [t for topic, t in topics if topic == TRANSFORMS_TOPIC] == list(range(0, 100_000_000, SCENE_PERIOD_NS))
    assert [t for topic, t in topics if topic == ROBOT_TOPIC] == [0]
    assert scene.records("/timing/host", 200_000_000, b"{}") == []


def test_convex_hull_of_points_is_counter_clockwise_without_inner_points():
    hull = convex_hull([(0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0.5), (1, 0.5)])
    assert hull == [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


def _messages(file) -> list:
    """The message definitions of a .proto file (a FileDescriptorProto or a descriptor), without the JSON names
    that protoc fills in for some generators and not others."""
    proto = file if isinstance(file, descriptor_pb2.FileDescriptorProto) else descriptor_pb2.FileDescriptorProto()
    if proto is not file:
        file.CopyToProto(proto)
    proto = descriptor_pb2.FileDescriptorProto.FromString(proto.SerializeToString())
    for message in proto.message_type:
        for field in message.field:
            field.ClearField("json_name")
    return [(proto.package, m.SerializeToString(deterministic=True)) for m in proto.message_type]


@pytest.fixture(scope="module")
def stand_log(tmp_path_factory):
    """A short run of the whole bench (standing, the hold controller)."""
    out = tmp_path_factory.mktemp("scene") / "stand.mcap"
    spec = f"udp:239.74.163.{10 + os.getpid() % 200}:{free_port_range()}"  # as conftest's udp_spec
    outcome = BenchRun(RunOptions(scenario.load("stand"), spec, out, duration_s=RUN_S, progress=False)).execute()
    assert outcome.passed
    return out


def test_a_bench_run_s_log_has_the_scene_in_foxglove_s_published_schemas(stand_log):
    """Each 3D channel is protobuf with the schema of Foxglove's published .proto (the message's descriptor in the
    log equals foxglove-schemas-protobuf's), every record decodes with Foxglove's class, the pelvis transform is
    the ground truth's base position at the same log time, and the robot is one SceneUpdate with every body."""
    log = BenchLogReader(stand_log)
    channels = {c.topic: c for c in log.summary.channels.values()}
    for topic in TOPIC_MESSAGES:
        if topic == REFERENCE_TOPIC:  # the stand's hold controller has no references
            assert topic not in channels
            continue
        channel = channels[topic]
        schema = log.summary.schemas[channel.schema_id]
        assert (channel.message_encoding, schema.encoding) == ("protobuf", "protobuf")
        decoder = DECODER[topic]
        assert schema.name == decoder.DESCRIPTOR.full_name
        files = descriptor_pb2.FileDescriptorSet.FromString(schema.data).file
        assert decoder.DESCRIPTOR.file.name in {f.name for f in files}
        for written in files:  # the message's file and every file it imports
            assert _messages(written) == _messages(decoder.DESCRIPTOR.file.pool.FindFileByName(written.name))
    counts = log.message_counts()
    assert counts[ROBOT_TOPIC] == 1
    assert counts[TRANSFORMS_TOPIC] == counts[TRUTH_TOPIC] == round(RUN_S * 1e9 / SCENE_PERIOD_NS)
    truth = {m.log_time_ns: m.data for m in log.messages(["/ground_truth"])}
    with open(stand_log, "rb") as f:
        raw = list(make_reader(f).iter_messages(topics=[TRANSFORMS_TOPIC, ROBOT_TOPIC]))
    for _, channel, message in raw:
        if channel.topic == ROBOT_TOPIC:
            robot = SceneUpdate.FromString(message.data)
            assert len(robot.entities) == 20 and {e.frame_id for e in robot.entities} >= {"pelvis", "sole_r"}
            continue
        pelvis = FrameTransforms.FromString(message.data).transforms[0]
        expected = truth[message.log_time]["base_position"]
        assert [pelvis.translation.x, pelvis.translation.y, pelvis.translation.z] == expected
        assert pelvis.timestamp.seconds * 10**9 + pelvis.timestamp.nanos == message.log_time
    configs = layout()["configById"]  # the shipped layout's channels are this log's (the stand has no references)
    shown = {p["value"].split(".")[0] for c in configs.values() for p in c.get("paths", [])}
    shown |= set(configs["3D!johnnie"]["topics"]) | {configs["RosOut!log"]["topicToRender"]}
    assert shown - {REFERENCE_TOPIC} <= set(log.topics)
    every = list(log.messages())  # the log tools' read of every channel still checks and reads
    assert sum(1 for m in every if m.topic == TRANSFORMS_TOPIC) == counts[TRANSFORMS_TOPIC]


def test_a_3d_record_that_does_not_decode_or_a_3d_topic_in_json_is_refused(tmp_path, model):
    path = tmp_path / "bad.mcap"
    log = BenchLog(path)
    good = RobotScene(model).transforms(mujoco.MjData(model).qpos.tolist(), 0).encode()
    log.encoded(TRANSFORMS_TOPIC, schema_of(TRANSFORMS_TOPIC), 0, good)
    log.encoded(TRANSFORMS_TOPIC, schema_of(TRANSFORMS_TOPIC), 20_000_000, b"\xff\xff\xff")
    log.write(log.channel(ROBOT_TOPIC, "foxglove.SceneUpdate", {}), 0, 0, b"{}")
    log.finish()
    reader = BenchLogReader(path)
    undecodable = r"channel /3d/transforms, log time 0.020000000 s: not a protobuf foxglove.FrameTransforms record \("
    with pytest.raises(LogReadError, match=undecodable):
        list(reader.messages([TRANSFORMS_TOPIC]))
    with pytest.raises(LogReadError, match=r"'/3d/robot' \(json/jsonschema/foxglove.SceneUpdate\) is not one of"):
        list(reader.messages([ROBOT_TOPIC]))
