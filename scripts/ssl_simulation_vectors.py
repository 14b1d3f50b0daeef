#!/usr/bin/python3
"""Writes tests/data/ssl_simulation_vectors.json: test vectors of the league's
simulation protocol (RobotControl, RobotControlResponse, SimulatorCommand,
SimulatorResponse), encoded by Python's protobuf (Debian's python3-protobuf)
from proto/*.proto compiled with protoc --python_out, not by keepout's C++.
Each vector is also parsed back and re-serialized to the same bytes.

    scripts/ssl_simulation_vectors.py            # writes the file
    scripts/ssl_simulation_vectors.py --check    # exit 1 if the file differs

Needs protoc (protobuf-compiler) and python3-protobuf; keepout's build needs neither."""
import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "data", "ssl_simulation_vectors.json")
PROTOS = ["ssl_gc_common.proto", "ssl_simulation_error.proto", "ssl_simulation_robot_control.proto",
          "ssl_simulation_robot_feedback.proto", "ssl_simulation_control.proto"]


def fields_of(message):
    """the set fields by .proto name in field-number order, as keepout ssl decode gives them"""
    out = {}
    for f, v in sorted(message.ListFields(), key=lambda fv: fv[0].number):
        out[f.name] = [value_of(f, x) for x in v] if f.label == f.LABEL_REPEATED else value_of(f, v)
    return out


def value_of(f, v):
    if f.type == f.TYPE_MESSAGE:
        return fields_of(v)
    if f.type == f.TYPE_ENUM:
        return f.enum_type.values_by_number[v].name
    return v  # a float field holds the float32 value, as a double


# (message, fields, note): the fields are set through protobuf's own JSON-like assignment below
VECTORS = [
    ("RobotControl", {"robot_commands": [{"id": 0, "move_command": {"local_velocity": {
        "forward": 1.5, "left": -0.25, "angular": 2.0}}}]}, "one robot, local velocity"),
    ("RobotControl", {"robot_commands": [
        {"id": 3, "move_command": {"local_velocity": {"forward": 0.0, "left": 0.0, "angular": 0.0}}},
        {"id": 15, "move_command": {"local_velocity": {"forward": -0.9, "left": 0.3, "angular": -4.0}}}]},
     "two robots, one held still (zeros are on the wire: required fields)"),
    ("RobotControl", {"robot_commands": [{"id": 1, "move_command": {"wheel_velocity": {
        "front_right": 1.0, "back_right": 1.0, "back_left": -1.0, "front_left": -1.0}}}]},
     "wheel velocities: keepout's parser refuses them (it reads local velocities)"),
    ("RobotControl", {"robot_commands": [{"id": 2, "kick_speed": 4.0, "dribbler_speed": 1000.0}]},
     "no move command: a kick and the dribbler"),
    ("RobotControl", {}, "no robot"),
    ("RobotControlResponse", {"feedback": [{"id": {"id": 0, "team": "YELLOW"}, "dribbler_ball_contact": False},
                                           {"id": {"id": 1, "team": "YELLOW"}, "dribbler_ball_contact": True}]},
     "feedback of two yellow robots"),
    ("RobotControlResponse", {"errors": [{"code": "UNSUPPORTED", "unsupported_capability":
                                          "SIMULATOR_CAPABILITY_MOVE_WHEEL_VELOCITY",
                                          "message": "wheel velocities are not supported"}]},
     "an error with its capability"),
    ("SimulatorCommand", {"control": {"teleport_robot": [
        {"id": {"id": 0, "team": "YELLOW"}, "x": -1.25, "y": 0.5, "orientation": 1.5707963705062866,
         "v_x": 0.0, "v_y": 0.0, "v_angular": 0.0},
        {"id": {"id": 0, "team": "BLUE"}, "x": 0.75, "y": -0.4, "orientation": -3.0, "v_x": 0.0, "v_y": 0.0,
         "v_angular": 0.0}],
        "teleport_ball": None}}, "two robots teleported at rest (keepout's reset, with the ball below)"),
    ("SimulatorCommand", {"control": {"teleport_ball": {"x": 0.0, "y": 0.1, "z": 0.0, "vx": 0.0, "vy": 0.0,
                                                        "vz": 0.0}}}, "the ball at rest"),
    ("SimulatorCommand", {"control": {"simulation_speed": 2.0}}, "the simulation's speed (keepout never sends it)"),
    ("SimulatorResponse", {}, "no error"),
    ("SimulatorResponse", {"errors": [{"code": "E1", "message": "teleport of an unknown robot"}]}, "an error"),
]


def assign(message, fields):
    for name, value in fields.items():
        if value is None:
            continue
        f = message.DESCRIPTOR.fields_by_name[name]
        if f.label == f.LABEL_REPEATED:
            for item in value:
                if f.type == f.TYPE_MESSAGE:
                    assign(getattr(message, name).add(), item)
                else:
                    getattr(message, name).append(item)
        elif f.type == f.TYPE_MESSAGE:
            assign(getattr(message, name), value)
        elif f.type == f.TYPE_ENUM:
            setattr(message, name, f.enum_type.values_by_name[value].number)
        else:
            setattr(message, name, value)


def build():
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["protoc", "-I", os.path.join(ROOT, "proto"), "-I", "/usr/include", "--python_out", tmp]
                       + PROTOS, check=True, cwd=os.path.join(ROOT, "proto"))
        sys.path.insert(0, tmp)
        modules = [importlib.import_module(p[:-len(".proto")] + "_pb2") for p in PROTOS]
        classes = {}
        for m in modules:
            for name in m.DESCRIPTOR.message_types_by_name:
                classes[name] = getattr(m, name)
        vectors = []
        for k, (name, fields, note) in enumerate(VECTORS):
            msg = classes[name]()
            assign(msg, fields)
            data = msg.SerializeToString()
            back = classes[name]()
            back.ParseFromString(data)
            assert back.SerializeToString() == data, name
            vectors.append({"id": f"sim-{k:03d}", "message": name, "length": len(data), "hex": data.hex(),
                            "fields": fields_of(back), "note": note})
        import google.protobuf
        return {
            "about": "The RoboCup SSL simulation protocol's datagrams (proto2, no package), from keepout's proto/ "
                     "files (written from the public message definitions of "
                     "github.com/RoboCup-SSL/ssl-simulation-protocol and ssl-game-controller's ssl_gc_common.proto)"
                     f", compiled with protoc --python_out and serialized by Python protobuf "
                     f"{google.protobuf.__version__} (Debian's python3-protobuf); every encoding parses back and "
                     "re-serializes to the same bytes. Made by scripts/ssl_simulation_vectors.py. 'fields' as in "
                     "robot_protocol_vectors.json: the set fields by .proto name in field-number order, enums by "
                     "name, floats as the exact float32 value written as a double. Values are made up.",
            "ssl_simulation": {"vectors": vectors},
        }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the file differs from what would be written")
    a = ap.parse_args()
    text = json.dumps(build(), indent=1) + "\n"
    if a.check:
        with open(OUT) as f:
            same = f.read() == text
        print(f"{OUT}: {'the same' if same else 'DIFFERS'}")
        return 0 if same else 1
    tmp = OUT + ".partial"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, OUT)
    print(f"wrote {len(VECTORS)} vectors to {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
