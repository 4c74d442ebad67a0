"""The Python module against closed forms, nuplan-devkit's own scores and hoplan's errors."""
import json
import math
import os
import types

import numpy as np
import pytest

import hoplan
import hoplan.nuplan as hn

MINI = os.environ.get("HOPLAN_FIXTURES", os.path.join(os.path.dirname(__file__), "..", "fixtures")) + "/nuplan-mini"


@pytest.fixture(scope="module")
def mini():
    return hoplan.Dataset(MINI)


def test_dataset_lists_the_three_challenge_scenarios(mini):
    types_ = sorted(s["type"] for s in mini.scenarios())
    assert types_ == ["following_lane_with_lead", "high_magnitude_speed", "starting_straight_traffic_light_intersection_traversal"]
    assert all(s["map"] == "us-nv-las-vegas-strip" for s in mini.scenarios())


def test_features_are_the_six_channel_raster(mini):
    token = mini.scenarios()[0]["token"]
    x = hoplan.features(mini, token, iteration=0)
    assert x.shape == (6, 224, 224) and x.dtype == np.float32
    # Channel 0: the Pacifica's box, x in [-1.127, 4.049], y in [-1.1485, 1.1485], holds
    # the pixel centres x = -0.75 .. 3.75 and y = -0.75 .. 0.75 (0.5 m apart): 10 x 4.
    assert float(x[0].sum()) == 40.0
    # Channel 5: the speed plane, speed / 30 m/s.
    s = mini.scenario(token)
    v = math.hypot(s["frames"][0]["ego"][4], s["frames"][0]["ego"][5])
    assert np.allclose(x[5], min(v / 30.0, 1.0), atol=1e-6)


def test_rasterize_closed_forms():
    # A 10 x 4 m box at the origin covers the pixel centres |x| < 5, |y| < 2: 20 x 8.
    r = hoplan.rasterize(boxes=[{"x": 0.0, "y": 0.0, "length": 10.0, "width": 4.0, "channel": 1, "value": 0.5}])
    assert r.shape == (6, 224, 224)
    assert float(r[1].sum()) == 0.5 * 160 and float(r[0].sum()) == 0.0
    # Forward is up: a square ahead (x in [20, 30]) lands in rows 56 - 30 .. 56 - 20 over 0.5 m.
    sq = hoplan.rasterize(polygons=[{"points": [[20, -5], [30, -5], [30, 5], [20, 5]]}], channels=1)
    rows = np.nonzero(sq[0].any(axis=1))[0]
    assert rows.min() == (56 - 30) * 2 and rows.max() == (56 - 20) * 2 - 1
    # The same primitives as the features' channel 0: the ego box.
    ego = hoplan.rasterize(boxes=[{"x": 1.461, "y": 0.0, "length": 5.176, "width": 2.297}], channels=1)
    assert float(ego.sum()) == 40.0
    with pytest.raises(ValueError, match="channel 7"):
        hoplan.rasterize(boxes=[{"x": 0, "y": 0, "length": 1, "width": 1, "channel": 7}])
    with pytest.raises(ValueError, match="coverage"):
        hoplan.rasterize(coverage="soft")


def test_network_forward_shapes_and_ranges(mini):
    net = hoplan.Network()  # the shipped hoplan-r18-small
    x = hoplan.features(mini, mini.scenarios()[0]["token"], iteration=0)
    out = net.forward(x)
    assert out["trajectory"].shape == (net.steps, 3)
    assert out["heatmap"].shape == (net.steps, 448, 448)
    assert out["occupancy"].shape == (net.steps, 224, 224)
    for k in ("heatmap", "occupancy"):
        assert 0.0 <= out[k].min() and out[k].max() <= 1.0
    # Deterministic: the same input, the same output bit for bit.
    again = net.forward(x)
    assert np.array_equal(out["trajectory"], again["trajectory"])
    # The plan goes forward for a car driving at ~10 m/s.
    assert out["trajectory"][-1, 0] > 20.0


def test_collision_map_closed_forms():
    T = 16
    agent = np.zeros((T, 224, 224), np.float32)
    drivable = np.ones((224, 224), np.float32)
    static = np.zeros((224, 224), np.float32)
    heat = np.zeros((T, 448, 448), np.float32)
    tau = np.zeros((T, 3))
    tau[:, 0] = np.arange(1, T + 1) * 2.5
    free = hoplan.collision_map(agent, static, drivable, heat, tau)
    assert free["overlap"].shape == (T, 224, 224)
    assert float(free["overlap"].max()) == 0.0
    assert all(p.shape[0] == 0 for p in free["collision_points"])
    # Everything left of y = 0 not drivable: rows are x, columns y (column c has
    # y = 56 - (c + 0.5) 0.5), so columns < 112 are y > 0. A footprint centred on the
    # boundary's far side reads nothing, one astride it about half.
    half = drivable.copy()
    half[:, :112] = 0.0
    m = hoplan.collision_map(agent, static, half, heat, tau)
    assert float(m["non_drivable"][0, 0, 0]) == 1.0 and float(m["non_drivable"][0, 0, 200]) == 0.0
    assert float(m["overlap"][0, 112, 150]) == 0.0  # y = -19 m: clear
    assert 0.3 < float(m["overlap"][0, 112, 112]) < 0.7  # astride y = 0
    assert all(p.shape[0] > 0 for p in m["collision_points"])


def test_solve_keeps_a_feasible_straight_reference():
    T = 16
    ref = np.zeros((T, 3))
    ref[:, 0] = 10.0 * 0.5 * np.arange(1, T + 1)  # 10 m/s straight on
    r = hoplan.solve([0.0, 0.0, 0.0, 10.0], ref)
    assert r["status"] in ("solved", "acceptable"), r["message"]
    assert r["states"].shape == (T + 1, 4) and r["controls"].shape == (T, 2)
    assert np.abs(r["states"][1:, 0] - ref[:, 0]).max() < 0.05
    assert np.abs(r["states"][:, 1]).max() < 1e-6
    with pytest.raises(ValueError):
        hoplan.solve([0.0, 0.0, 0.0], ref)  # three numbers: not a state


def test_simulate_reproduces_the_devkits_idm_scores(mini):
    with open(os.path.join(MINI, "expected", "cls_nr_idm.json")) as f:
        text = f.read().replace("-Infinity", "null").replace("Infinity", "null").replace("NaN", "null")
    expected = {s["token"]: s["score"] for s in json.loads(text)["scenarios"]}
    results = hoplan.simulate(mini, planner="idm", challenge="cls-nr")
    assert len(results) == 3
    for r in results:
        assert not r["failed"], r["failure"]
        assert abs(r["score"] - expected[r["token"]]) < 1e-6, r["type"]
        assert r["metrics"]["no_ego_at_fault_collisions"] == 1.0


def _devkit_like_history(frames):
    """hoplan's frames dressed as the devkit's EgoState / DetectionsTracks / light data."""
    ns = types.SimpleNamespace
    egos, obs = [], []
    for f in frames:
        t, x, y, h, vx, vy, ax, ay, w = f["ego"]
        egos.append(
            ns(
                time_point=ns(time_us=int(t)),
                rear_axle=ns(x=x, y=y, heading=h),
                dynamic_car_state=ns(rear_axle_velocity_2d=ns(x=vx, y=vy), rear_axle_acceleration_2d=ns(x=ax, y=ay), angular_velocity=w),
            )
        )
        tracked = []
        for o in f["objects"]:
            kind = ns(name=o["type"].upper())
            obj = ns(track_token=o["token"], tracked_object_type=kind, center=ns(x=o["x"], y=o["y"], heading=o["heading"]),
                     box=ns(length=o["length"], width=o["width"]))
            if o["type"] in ("vehicle", "pedestrian", "bicycle"):
                obj.velocity = ns(x=o["vx"], y=o["vy"])
            tracked.append(obj)
        obs.append(ns(tracked_objects=ns(tracked_objects=tracked)))
    return egos, obs


def test_devkit_conversion_round_trips_hoplans_frames_and_drives_the_planner(mini):
    token = mini.scenarios()[0]["token"]
    s = mini.scenario(token)
    frames = s["history"] + [s["frames"][0]]
    egos, obs = _devkit_like_history(frames)
    lights = [types.SimpleNamespace(lane_connector_id=i, status=types.SimpleNamespace(name=st.upper())) for i, st in frames[-1]["lights"]]
    ego, objects, pairs = hn.planner_input(egos, obs, lights)
    assert np.array_equal(ego, np.array([f["ego"] for f in frames]))
    for got, want in zip(objects, (f["objects"] for f in frames)):
        assert sorted(got, key=lambda o: o["token"]) == sorted(
            [dict(o, vx=o["vx"] if o["type"] in ("vehicle", "pedestrian", "bicycle") else 0.0,
                  vy=o["vy"] if o["type"] in ("vehicle", "pedestrian", "bicycle") else 0.0) for o in want],
            key=lambda o: o["token"])
    assert pairs == [tuple(p) for p in frames[-1]["lights"]]

    p = hoplan.Planner("idm", mini.maps_root, s["map"])
    p.initialize(s["route_roadblock_ids"], s["mission_goal"])
    plan = p.compute(0, ego, objects, pairs)
    assert plan.shape == (17, 4)
    assert plan[0, 0] == ego[-1, 0] and plan[-1, 0] - plan[0, 0] == 8_000_000
    # Starts at the ego (projected on its lane: within half a metre) and drives on.
    assert math.hypot(plan[0, 1] - ego[-1, 1], plan[0, 2] - ego[-1, 2]) < 0.5
    assert math.hypot(plan[-1, 1] - plan[0, 1], plan[-1, 2] - plan[0, 2]) > 40.0


def test_errors_are_hoplans_messages(mini):
    with pytest.raises((ValueError, RuntimeError), match="no-such-dir"):
        hoplan.Dataset("/no-such-dir")
    with pytest.raises(ValueError, match="no challenge scenario with token 'ffff'"):
        hoplan.features(mini, "ffff")
    with pytest.raises((ValueError, RuntimeError), match="missing.safetensors"):
        hoplan.Network(weights="/tmp/missing.safetensors")
    with pytest.raises(ValueError, match="unknown planner"):
        hoplan.simulate(mini, planner="nope")
    p = hoplan.Planner("idm", mini.maps_root, "us-nv-las-vegas-strip")
    with pytest.raises(RuntimeError, match="initialize"):
        p.compute(0, np.zeros((1, 9)), [[]], [])
    with pytest.raises(ValueError, match="tracked object type"):
        hn.object_dict(types.SimpleNamespace(tracked_object_type=types.SimpleNamespace(name="UFO")))
    with pytest.raises(ValueError, match="not an integer"):
        hn._route_ids(["abc"])


def test_devkit_planners_need_the_devkit():
    try:
        import nuplan  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="nuplan-devkit"):
            hn.HoplanPlanner  # noqa: B018
    else:
        assert issubclass(hn.HoplanIdmPlanner, object)
