# hoplan's PDM-Closed-style planner inside the devkit.
pdm_closed_hoplan:
  _target_: hoplan.nuplan.HoplanPdmClosedPlanner
  _convert_: 'all'
  map_root: ${oc.env:NUPLAN_MAPS_ROOT}
