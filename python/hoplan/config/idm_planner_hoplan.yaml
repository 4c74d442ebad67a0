# hoplan's port of the devkit's IDM planner, inside the devkit (for comparison with its own).
idm_planner_hoplan:
  _target_: hoplan.nuplan.HoplanIdmPlanner
  _convert_: 'all'
  map_root: ${oc.env:NUPLAN_MAPS_ROOT}
