from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

class Dataset:
    """A nuPlan-format dataset (maps/ and data/): its challenge scenarios."""
    def __init__(self, root: str) -> None: ...
    def scenarios(self) -> list[dict[str, str]]:
        """The challenge scenarios: dicts of token, type, log, map."""
    def scenario(self, token: str) -> dict[str, Any]:
        """One scenario as logged: token, type, log, map, route_roadblock_ids,
        mission_goal, history (21 samples before iteration 0) and frames, each a dict of
        ego (t_us, x, y, heading, vx, vy, ax, ay, yaw_rate), objects and lights as
        Planner.compute takes them."""
    @property
    def root(self) -> str: ...
    @property
    def maps_root(self) -> str: ...

def rasterize(
    polygons: Sequence[dict[str, Any]] = ...,
    polylines: Sequence[dict[str, Any]] = ...,
    boxes: Sequence[dict[str, Any]] = ...,
    channels: int = 6,
    rows: int = 224,
    cols: int = 224,
    resolution: float = 0.5,
    coverage: str = "hard",
) -> F32:
    """The raster kernel on primitives in metres of the grid's frame (the grid centred on
    the origin, x up, y left): polygons {points (N, 2), channel, value}, polylines
    {points, width, channel, value}, boxes {x, y, heading, length, width, channel, value};
    max-combined into (channels, rows, cols). coverage: hard | aa2 | aa4."""

def features(dataset: Dataset, token: str, iteration: int = 0) -> F32:
    """The 6-channel raster (6, 224, 224) of a scenario at an iteration (docs/conventions.md)."""

class Network:
    """The hoplan network on the CPU; weights default to the model that ships for the preset."""
    def __init__(self, preset: str = "hoplan-r18-small", weights: Optional[str] = None) -> None: ...
    def forward(self, raster: npt.ArrayLike) -> dict[str, F32]:
        """raster (6, H, W) -> trajectory (T, 3), heatmap (T, 2H, 2W), occupancy (T, H, W)."""
    @property
    def steps(self) -> int: ...

def collision_map(
    agent: npt.ArrayLike,
    static: npt.ArrayLike,
    drivable: npt.ArrayLike,
    heatmap: npt.ArrayLike,
    tau: npt.ArrayLike,
    collision_points: int = 128,
    heatmap_points: int = 20,
) -> dict[str, Any]:
    """Eq. 1-2 and the point selection: non_drivable and overlap (T, H, W), and per step
    (N, 3) arrays of x, y, weight: collision_points and heatmap_points."""

def solve(
    initial: npt.ArrayLike,
    reference: npt.ArrayLike,
    collision_points: Sequence[npt.ArrayLike] = ...,
    heatmap_points: Sequence[npt.ArrayLike] = ...,
    dt: float = 0.5,
    time_limit: float = 0.05,
) -> dict[str, Any]:
    """The post-solver (eq. 3-5): status, message, states (T+1, 4), controls (T, 2),
    iterations, solve_seconds."""

def simulate(
    dataset: Dataset,
    planner: str = "idm",
    challenge: str = "cls-nr",
    tokens: Sequence[str] = ...,
    options: Sequence[str] = ...,
) -> list[dict[str, Any]]:
    """Simulates scenarios and scores them as nuPlan does: token, type, log, score,
    metrics, failed, failure per scenario."""

def planner_names() -> list[str]: ...

class Planner:
    """One of hoplan's planners on a map, stepped from Python."""
    def __init__(self, name: str, map_root: str, map_name: str, options: Sequence[str] = ...) -> None: ...
    def initialize(self, route_roadblock_ids: Sequence[int], mission_goal: Optional[Sequence[float]] = None) -> None: ...
    def compute(
        self,
        iteration: int,
        ego_history: npt.ArrayLike,
        objects: Sequence[Sequence[dict[str, Any]]],
        lights: Sequence[tuple[int, str]],
    ) -> F64:
        """ego_history (N, 9): t_us, x, y, heading, vx, vy, ax, ay, yaw_rate (rear axle,
        ego frame), oldest first; objects: per history row, dicts of token, type, x, y,
        heading, length, width, vx, vy; lights: (lane connector id, status).
        -> (K, 4): t_us, x, y, heading of the rear axle, now to >= 8 s."""
    @property
    def name(self) -> str: ...
