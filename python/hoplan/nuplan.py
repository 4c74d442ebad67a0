"""hoplan's planners inside nuplan-devkit.

`HoplanPlanner`, `HoplanIdmPlanner` and `HoplanPdmClosedPlanner` subclass the devkit's
`AbstractPlanner`: each step converts the devkit's `PlannerInput` (ego history,
`DetectionsTracks`, traffic lights) to hoplan's scene model, runs the hoplan planner of
that name on the same map file (read by hoplan from the devkit's maps root), and returns
an `InterpolatedTrajectory` of rear-axle states. nuplan-devkit is imported only when one
of these classes is first used; the conversion functions below need only objects with the
devkit's attribute names, so they are tested without it (tests/python).

In the devkit, drop one of `hoplan/config/*.yaml` into
`nuplan/planning/script/config/simulation/planner/` and run, e.g.:

    python nuplan/planning/script/run_simulation.py planner=hoplan_planner ...
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

import numpy as np

from . import _hoplan

# The devkit's TrackedObjectType names -> hoplan's category names.
_TYPES = {
    "VEHICLE": "vehicle",
    "PEDESTRIAN": "pedestrian",
    "BICYCLE": "bicycle",
    "TRAFFIC_CONE": "traffic_cone",
    "BARRIER": "barrier",
    "CZONE_SIGN": "czone_sign",
    "GENERIC_OBJECT": "generic_object",
}


def ego_row(ego: Any) -> list[float]:
    """A devkit EgoState as hoplan's row: t_us, x, y, heading (rear axle), vx, vy, ax, ay
    (rear axle, ego frame), yaw rate."""
    d = ego.dynamic_car_state
    v, a = d.rear_axle_velocity_2d, d.rear_axle_acceleration_2d
    return [
        float(ego.time_point.time_us),
        ego.rear_axle.x,
        ego.rear_axle.y,
        ego.rear_axle.heading,
        v.x,
        v.y,
        a.x,
        a.y,
        float(getattr(d, "angular_velocity", 0.0)),
    ]


def object_dict(obj: Any) -> dict[str, Any]:
    """A devkit TrackedObject (agent or static object) as hoplan's dict."""
    name = getattr(obj.tracked_object_type, "name", str(obj.tracked_object_type)).upper()
    if name not in _TYPES:
        raise ValueError(f"tracked object type {name!r} is not one hoplan knows ({', '.join(_TYPES)})")
    velocity = getattr(obj, "velocity", None)  # static objects have none
    return {
        "token": str(obj.track_token),
        "type": _TYPES[name],
        "x": obj.center.x,
        "y": obj.center.y,
        "heading": obj.center.heading,
        "length": obj.box.length,
        "width": obj.box.width,
        "vx": velocity.x if velocity is not None else 0.0,
        "vy": velocity.y if velocity is not None else 0.0,
    }


def objects_of(observation: Any) -> list[dict[str, Any]]:
    """The tracked objects of a devkit DetectionsTracks (EGO entries left out)."""
    tracked = observation.tracked_objects.tracked_objects
    return [object_dict(o) for o in tracked if getattr(o.tracked_object_type, "name", "") != "EGO"]


def light_pair(light: Any) -> tuple[int, str]:
    """A devkit TrafficLightStatusData as (lane connector id, status)."""
    status = getattr(light.status, "name", str(light.status)).lower()
    return int(light.lane_connector_id), status


def planner_input(ego_states: Sequence[Any], observations: Sequence[Any], lights: Iterable[Any]):
    """The devkit's history buffer (ego states and observations, oldest first) and lights
    as hoplan.Planner.compute's ego_history, objects and lights."""
    if len(ego_states) != len(observations):
        raise ValueError(f"history: {len(ego_states)} ego states but {len(observations)} observations")
    ego = np.array([ego_row(e) for e in ego_states], dtype=np.float64)
    objects = [objects_of(o) for o in observations]
    return ego, objects, [light_pair(lt) for lt in lights]


def _route_ids(ids: Iterable[Any]) -> list[int]:
    out = []
    for i in ids:
        try:
            out.append(int(i))
        except (TypeError, ValueError) as e:
            raise ValueError(f"route roadblock id {i!r} is not an integer (hoplan reads nuPlan's integer map ids)") from e
    return out


def _make_classes():
    try:
        from nuplan.common.actor_state.ego_state import EgoState
        from nuplan.common.actor_state.state_representation import StateSE2, StateVector2D, TimePoint
        from nuplan.common.actor_state.vehicle_parameters import get_pacifica_parameters
        from nuplan.planning.simulation.observation.observation_type import DetectionsTracks
        from nuplan.planning.simulation.planner.abstract_planner import AbstractPlanner
        from nuplan.planning.simulation.trajectory.interpolated_trajectory import InterpolatedTrajectory
    except ImportError as e:
        raise ImportError(
            "hoplan.nuplan's planners run inside nuplan-devkit, which is not importable here "
            f"({e}); install nuplan-devkit in this Python first"
        ) from e

    class _HoplanDevkitPlanner(AbstractPlanner):
        requires_scenario = False
        _hoplan_name = "hoplan"

        def __init__(self, map_root: str, options: Sequence[str] = ()):
            self._map_root = map_root
            self._options = list(options)
            self._planner = None
            self._vehicle = get_pacifica_parameters()

        def name(self) -> str:
            return f"hoplan.{self._hoplan_name}"

        def observation_type(self):
            return DetectionsTracks

        def initialize(self, initialization):
            init = initialization[0] if isinstance(initialization, list) else initialization
            self._planner = _hoplan.Planner(self._hoplan_name, self._map_root, init.map_api.map_name, self._options)
            goal = init.mission_goal
            self._planner.initialize(_route_ids(init.route_roadblock_ids), None if goal is None else [goal.x, goal.y, goal.heading])

        def compute_planner_trajectory(self, current_input):
            batch = isinstance(current_input, list)
            inp = current_input[0] if batch else current_input
            if self._planner is None:
                raise RuntimeError(f"{self.name()}: initialize() was not called")
            ego, objects, lights = planner_input(inp.history.ego_states, inp.history.observations, inp.traffic_light_data or [])
            rows = self._planner.compute(int(inp.iteration.index), ego, objects, lights)
            traj = InterpolatedTrajectory(self._states(rows))
            return [traj] if batch else traj

        def _states(self, rows: np.ndarray):
            # Speeds and accelerations along the plan by finite differences (the devkit's
            # controller tracks the poses; these only fill the states).
            t = rows[:, 0] * 1e-6
            xy = rows[:, 1:3]
            step = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.maximum(np.diff(t), 1e-9)
            speed = np.concatenate([step[:1], step])
            accel = np.concatenate([[0.0], np.diff(speed) / np.maximum(np.diff(t), 1e-9)])
            return [
                EgoState.build_from_rear_axle(
                    rear_axle_pose=StateSE2(r[1], r[2], r[3]),
                    rear_axle_velocity_2d=StateVector2D(v, 0.0),
                    rear_axle_acceleration_2d=StateVector2D(a, 0.0),
                    tire_steering_angle=0.0,
                    time_point=TimePoint(int(r[0])),
                    vehicle_parameters=self._vehicle,
                )
                for r, v, a in zip(rows, speed, accel)
            ]

    class HoplanPlanner(_HoplanDevkitPlanner):
        """hoplan's planner (network, collision map, post-solver and hoplan's rules)."""

        _hoplan_name = "hoplan"

    class HoplanIdmPlanner(_HoplanDevkitPlanner):
        """hoplan's port of the devkit's IDMPlanner."""

        _hoplan_name = "idm"

    class HoplanPdmClosedPlanner(_HoplanDevkitPlanner):
        """hoplan's PDM-Closed-style planner."""

        _hoplan_name = "pdm_closed"

    return {c.__name__: c for c in (HoplanPlanner, HoplanIdmPlanner, HoplanPdmClosedPlanner)}


_classes: dict[str, type] = {}


def __getattr__(name: str):
    # The planner classes are made on first use, so `import hoplan.nuplan` works without the devkit.
    if name in ("HoplanPlanner", "HoplanIdmPlanner", "HoplanPdmClosedPlanner"):
        if not _classes:
            _classes.update(_make_classes())
        return _classes[name]
    raise AttributeError(f"module 'hoplan.nuplan' has no attribute {name!r}")
