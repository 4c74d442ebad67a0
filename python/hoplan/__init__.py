"""hoplan: the Imitation with Spatial-Temporal Heatmap planner, from Python.

The stages of the paper's planner as functions on numpy arrays (float32 / float64,
C-contiguous; other arrays are converted, with one copy), nuPlan's reader and hoplan's
simulator, and hoplan's planners stepped one 0.1 s iteration at a time. Everything runs
on hoplan's CPU kernels. Errors are hoplan's own messages: ValueError for bad input,
RuntimeError otherwise.

    import hoplan
    ds = hoplan.Dataset("tests/fixtures/nuplan-mini")
    token = ds.scenarios()[0]["token"]
    x = hoplan.features(ds, token, iteration=0)          # (6, 224, 224)
    out = hoplan.Network().forward(x)                    # trajectory, heatmap, occupancy
    scores = hoplan.simulate(ds, planner="idm", challenge="cls-nr")

`hoplan.nuplan` holds planners for nuplan-devkit (imported only when used).
"""
from ._hoplan import (  # noqa: F401
    Dataset,
    Network,
    Planner,
    collision_map,
    features,
    planner_names,
    rasterize,
    simulate,
    solve,
)

__all__ = ["Dataset", "Network", "Planner", "collision_map", "features", "planner_names", "rasterize", "simulate", "solve"]
